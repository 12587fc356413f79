"""The supervised worker pool: every case that used to hang the runner with workers=2.

Each test has a timeout (pytest-timeout), so a regression fails instead of
hanging CI. The closed loop is x' = -x + u with u = -x (or a controller that
turns NaN for x > NAN_ABOVE, which makes Drake's error-controlled step loop
for ever inside C++, ignoring SIGINT).
"""

from __future__ import annotations

import dataclasses
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.primitives import MatrixGain

from diagrams.closed_loop import assemble_closed_loop
from diagrams.monte_carlo import run_monte_carlo
from diagrams.monte_carlo.records import ERROR, STAGE_BUDGET, STAGE_JUDGE, STAGE_WORKER, SUCCESS
from diagrams.monte_carlo.session import JUDGE_OVERRUN
from diagrams.tracking_judge import TrackingJudge
from systems import process_pools
from systems.errors import ClosedLoopBuildError, MonteCarloInterrupted
from systems.process_pools import idle_worker_pids, shutdown_process_pools
from tests.diagrams.monte_carlo.fault_loops import HangingJudge as _HangingJudge
from tests.diagrams.monte_carlo.fault_loops import InterruptingJudge as _InterruptingJudge
from tests.diagrams.monte_carlo.fault_loops import KillingJudge as _KillingJudge
from tests.diagrams.monte_carlo.fault_loops import NanAbove as _NanAbove
from tests.diagrams.monte_carlo.fault_loops import RaisingJudge as _RaisingJudge
from tests.diagrams.monte_carlo.fault_loops import alive as _alive
from tests.diagrams.monte_carlo.fault_loops import decay as _decay
from tests.diagrams.monte_carlo.fault_loops import options as _options
from tests.diagrams.monte_carlo.fault_loops import samples as _samples
from tests.diagrams.monte_carlo.fault_loops import tracking_judge as _judge
from tests.diagrams.monte_carlo.fault_loops import workers_of

HANG_GUARD_S = 120  # pytest-timeout: a regression fails here instead of hanging CI


@dataclasses.dataclass(frozen=True)
class _StableLoop:
    nan_above: bool = False

    def build(self):
        controller = _NanAbove() if self.nan_above else MatrixGain(np.array([[-1.0]]))
        return assemble_closed_loop(_decay(), controller)


@dataclasses.dataclass(frozen=True)
class _RaisingFactory:
    def build(self):
        raise ValueError("no plant here")


@pytest.mark.timeout(HANG_GUARD_S)
def test_a_factory_whose_build_raises_fails_fast_naming_it():
    start = time.perf_counter()
    with pytest.raises(ClosedLoopBuildError, match=r"_RaisingFactory.*ValueError: no plant"):
        run_monte_carlo(_RaisingFactory(), _judge(), _samples(12), _options())
    assert time.perf_counter() - start < HANG_GUARD_S / 4  # no respawn loop


@pytest.mark.timeout(HANG_GUARD_S)
def test_a_worker_killed_once_is_retried_and_nothing_is_lost(tmp_path):
    samples = _samples(12)
    clean = run_monte_carlo(_StableLoop(), _judge(), samples, _options())
    judge = _KillingJudge(_judge(), victim=4, markers=str(tmp_path), times=1)
    result = run_monte_carlo(_StableLoop(), judge, samples, _options())
    assert len(list(tmp_path.glob("kill-*"))) == 1  # it really died once
    assert result.num_errors == 0 and np.all(result.verdicts == SUCCESS)
    np.testing.assert_array_equal(result.metrics, clean.metrics)
    np.testing.assert_array_equal(result.final_states, clean.final_states)


@pytest.mark.timeout(HANG_GUARD_S)
def test_a_sample_that_kills_its_worker_twice_is_an_error_and_the_rest_is_kept(tmp_path):
    samples = _samples(12)
    judge = _KillingJudge(_judge(), victim=7, markers=str(tmp_path), times=2)
    result = run_monte_carlo(_StableLoop(), judge, samples, _options())
    assert len(list(tmp_path.glob("kill-*"))) == 2
    assert [e.index for e in result.errors] == [7]
    error = result.errors[0]
    assert error.stage == STAGE_WORKER and error.seed == 107
    assert "SIGKILL" in error.message and "retried alone" in error.message
    assert result.verdicts[7] == ERROR
    assert np.all(np.delete(result.verdicts, 7) == SUCCESS)


@pytest.mark.slow
@pytest.mark.timeout(HANG_GUARD_S)
def test_a_run_stuck_inside_drake_is_killed_and_recorded():
    samples = _samples(9, bad=(5,))
    options = _options(run_wall_budget_s=0.3)
    result = run_monte_carlo(_StableLoop(nan_above=True), _judge(), samples, options)
    assert [e.index for e in result.errors] == [5]
    assert result.errors[0].stage == STAGE_BUDGET
    assert "stuck inside the simulator" in result.errors[0].message
    assert np.all(np.delete(result.verdicts, 5) == SUCCESS)


@pytest.mark.timeout(HANG_GUARD_S)
def test_a_judge_that_raises_on_one_sample_loses_nothing_else():
    samples = _samples(10)
    result = run_monte_carlo(_StableLoop(), _RaisingJudge(_judge(), victim=3), samples,
                             _options())
    assert [e.index for e in result.errors] == [3]
    error = result.errors[0]
    assert error.stage == STAGE_JUDGE and error.exception_type == "ZeroDivisionError"
    assert "RaisingJudge" in error.message and "divided by zero" in error.message
    assert np.all(np.delete(result.verdicts, 3) == SUCCESS)
    assert result.success_rate == pytest.approx(0.9)


@pytest.mark.timeout(HANG_GUARD_S)
def test_a_worker_that_cannot_build_under_spawn_fails_fast():
    factory = _BuildsOnlyIn(os.getpid())
    with pytest.raises(ClosedLoopBuildError, match="only in the parent"):
        run_monte_carlo(factory, _judge(), _samples(6), _options(start_method="spawn"))


@dataclasses.dataclass(frozen=True)
class _BuildsOnlyIn:
    parent_pid: int

    def build(self):
        if os.getpid() != self.parent_pid:
            raise RuntimeError("this factory builds only in the parent")
        return _StableLoop().build()


@pytest.mark.timeout(HANG_GUARD_S)
def test_the_next_batch_reuses_the_workers_and_none_outlives_their_idle_time(monkeypatch):
    shutdown_process_pools()
    before = workers_of(os.getpid())
    first = run_monte_carlo(_StableLoop(), _judge(), _samples(12), _options())
    kept = set(idle_worker_pids())
    assert len(kept) == 2 and kept <= workers_of(os.getpid())
    second = run_monte_carlo(_StableLoop(nan_above=True), _judge(), _samples(12), _options())
    assert set(idle_worker_pids()) == kept  # the same processes ran the other closed loop
    assert np.array_equal(first.final_states, second.final_states)
    monkeypatch.setattr(process_pools, "IDLE_S", 0.2)
    run_monte_carlo(_StableLoop(), _judge(), _samples(4), _options())
    deadline = time.monotonic() + 30
    while workers_of(os.getpid()) - before and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not workers_of(os.getpid()) - before and not idle_worker_pids()


@pytest.mark.timeout(HANG_GUARD_S)
def test_a_batch_that_breaks_its_pool_leaves_no_worker_behind(tmp_path):
    shutdown_process_pools()
    before = workers_of(os.getpid())
    run_monte_carlo(_StableLoop(), _judge(), _samples(4), _options())
    reused = set(idle_worker_pids())
    judge = _KillingJudge(_judge(), victim=4, markers=str(tmp_path), times=1)
    result = run_monte_carlo(_StableLoop(), judge, _samples(12), _options())
    killed = {int(marker.name.split("-")[-1]) for marker in tmp_path.glob("kill-*")}
    assert result.num_errors == 0 and len(killed) == 1 and killed <= reused
    assert not (reused & set(idle_worker_pids()))  # the broken pool was stopped, not kept
    shutdown_process_pools()
    assert workers_of(os.getpid()) <= before


INTERRUPT_SCRIPT = '''
import signal
import sys

# A terminal's Ctrl-C: Python's handler even when this test runs as a background job,
# whose children inherit SIGINT ignored (then Ctrl-C never reaches a KeyboardInterrupt)
signal.signal(signal.SIGINT, signal.default_int_handler)
import numpy as np
from pydrake.systems.framework import LeafSystem
from diagrams.tracking_judge import TrackingJudge
from diagrams.closed_loop import assemble_closed_loop
from diagrams.monte_carlo import MonteCarloOptions, MonteCarloSamples, run_monte_carlo
from systems.box import Box
from systems.errors import MonteCarloInterrupted
from systems.plants import Plant


class NanController(LeafSystem):  # a NaN input: Drake loops for ever inside one step
    def __init__(self):
        super().__init__()
        self.DeclareVectorInputPort("x", 1)
        self.DeclareVectorOutputPort("u", 1, lambda context, out: out.SetAtIndex(0, np.nan))


class Stuck:
    def build(self):
        plant = Plant("decay", lambda x, u: [-x[0] + u[0]], ("x",), ("u",),
                      Box([-np.inf], [np.inf]))
        return assemble_closed_loop(plant, NanController())


if __name__ == "__main__":  # the workers import this script again
    samples = MonteCarloSamples(np.ones((8, 1)), np.zeros(8), np.full(8, 5.0), np.arange(8))
    options = MonteCarloOptions(workers=2, chunk_size=1, run_wall_budget_s=600.0)
    try:
        run_monte_carlo(Stuck(), TrackingJudge(np.zeros(1), 1e-2), samples, options)
    except MonteCarloInterrupted as interrupted:
        partial = interrupted.partial
        print("interrupted", partial.num_runs, partial.interrupted,
              {e.stage for e in partial.errors}, flush=True)
        sys.exit(3)
    print("not interrupted", flush=True)
'''


@pytest.mark.slow
@pytest.mark.timeout(HANG_GUARD_S)
def test_ctrl_c_stops_stuck_workers_and_raises_promptly(tmp_path):
    import subprocess
    import sys

    script = tmp_path / "interrupt_me.py"
    script.write_text(INTERRUPT_SCRIPT)
    root = Path(__file__).resolve().parents[3]
    child = subprocess.Popen([sys.executable, str(script)], cwd=root, start_new_session=True,
                             env={**os.environ, "PYTHONPATH": str(root)},
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        workers = _wait_for_workers(child.pid, 2, HANG_GUARD_S / 3)
        time.sleep(0.5)  # let them enter the endless step
        assert all(_alive(pid) for pid in workers)
        interrupted_at = time.perf_counter()
        os.killpg(child.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
        out, err = child.communicate(timeout=HANG_GUARD_S / 3)
    finally:
        if child.poll() is None:
            os.killpg(child.pid, signal.SIGKILL)
    assert time.perf_counter() - interrupted_at < 10.0, "Ctrl-C took too long"
    assert child.returncode == 3, err
    assert out.startswith("interrupted 8 True {'interrupted'}")
    assert not any(_alive(pid) for pid in workers)


def _wait_for_workers(pid: int, count: int, timeout: float) -> set[int]:
    deadline = time.perf_counter() + timeout
    while time.perf_counter() < deadline:
        workers = workers_of(pid)
        if len(workers) >= count:
            return workers
        time.sleep(0.05)
    raise AssertionError(f"process {pid} never started {count} workers")


@dataclasses.dataclass(frozen=True)
class _DiesWritingItsResultJudge:
    """On sample ``victim`` the worker starts a result message it never finishes, then dies:
    the executor's manager thread then blocks for ever on the rest of the message."""

    inner: TrackingJudge
    victim: int
    markers: str

    @property
    def metric_names(self):
        return self.inner.metric_names

    def __call__(self, record):
        if record.index == self.victim and not list(Path(self.markers).glob("died-*")):
            (Path(self.markers) / f"died-{os.getpid()}").touch()
            import struct
            import sys

            frame = sys._getframe()
            while "result_queue" not in frame.f_locals:
                frame = frame.f_back
            writer = frame.f_locals["result_queue"]._writer
            os.write(writer.fileno(), struct.pack("!i", 2**20) + b"the first bytes")
            os.kill(os.getpid(), signal.SIGKILL)
        return self.inner(record)


@pytest.mark.slow
@pytest.mark.timeout(HANG_GUARD_S)
def test_a_worker_killed_while_sending_its_result_does_not_hang_the_pool(tmp_path):
    samples = _samples(9)
    clean = run_monte_carlo(_StableLoop(), _judge(), samples, _options())
    judge = _DiesWritingItsResultJudge(_judge(), victim=4, markers=str(tmp_path))
    result = run_monte_carlo(_StableLoop(), judge, samples, _options())
    assert list(tmp_path.glob("died-*"))
    assert result.num_errors == 0
    np.testing.assert_array_equal(result.metrics, clean.metrics)


@pytest.mark.timeout(HANG_GUARD_S)
def test_a_judge_that_hangs_is_killed_and_blamed_on_the_judge():
    start = time.perf_counter()
    judge = _HangingJudge(_judge(), victim=4, seconds=HANG_GUARD_S)
    result = run_monte_carlo(_StableLoop(), judge, _samples(9), _options(run_wall_budget_s=0.3))
    assert time.perf_counter() - start < HANG_GUARD_S / 4  # killed, not waited for
    assert [(e.index, e.stage, e.exception_type) for e in result.errors] == \
        [(4, STAGE_JUDGE, JUDGE_OVERRUN)]
    assert "the judge was still going" in result.errors[0].message
    assert "its worker was killed" in result.errors[0].message
    assert np.all(np.delete(result.verdicts, 4) == SUCCESS)


@pytest.mark.timeout(HANG_GUARD_S)
def test_a_judge_raising_keyboard_interrupt_in_a_worker_is_its_samples_judge_error():
    try:
        result = run_monte_carlo(_StableLoop(), _InterruptingJudge(_judge(), victim=4),
                                 _samples(9), _options())
    except MonteCarloInterrupted as interrupted:
        pytest.fail(f"the judge's own KeyboardInterrupt stopped the batch: {interrupted}")
    assert not result.interrupted
    assert [(e.index, e.stage, e.exception_type) for e in result.errors] == \
        [(4, STAGE_JUDGE, "KeyboardInterrupt")]
    assert "InterruptingJudge" in result.errors[0].message
    assert np.all(np.delete(result.verdicts, 4) == SUCCESS)
