"""Monte-Carlo on a Dask cluster: the local pool's results, and its fault guarantees where Dask
allows them (a 2-worker LocalCluster started and stopped by the tests themselves).

Each test has a timeout (pytest-timeout), so a regression fails instead of hanging CI. The
closed loop is x' = -x + u with u = -x, or a controller that turns NaN for x > NAN_ABOVE
(Drake's error-controlled step then loops for ever inside C++).
"""

from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import dask
import numpy as np
import pytest
from distributed import Client, LocalCluster
from pydrake.systems.primitives import MatrixGain

from diagrams.closed_loop import TrackingClosedLoopFactory, assemble_closed_loop
from diagrams.initial_states import samples_around_reference
from diagrams.monte_carlo import MonteCarloOptions, run_monte_carlo
from diagrams.monte_carlo.records import ERROR, STAGE_BUDGET, STAGE_JUDGE, STAGE_WORKER, SUCCESS
from diagrams.monte_carlo.session import JUDGE_OVERRUN
from diagrams.tracking_judge import TrackingJudge
from systems.errors import ClosedLoopBuildError, MonteCarloInterrupted
from systems.executors import (
    LOCAL_CLUSTER_HTTP,
    DaskExecutor,
    ExecutorOptions,
    InProcessExecutor,
    open_executor,
)
from systems.lqr.tracker import TwoStageTrackerOptions, design_two_stage_tracker
from systems.plants import Pendulum, PendulumParameters
from systems.trajopt.catalog import paper_reference
from tests.diagrams.monte_carlo.fault_loops import TOLERANCE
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

pytestmark = [pytest.mark.timeout(300),  # a hang guard: a regression fails, CI does not stall
              pytest.mark.slow]  # every test starts a Dask cluster

HANG_GUARD_S = 180
SLOW_JUDGE_S = 0.3
CHUNK = 20
STOPPED_WITHIN = 6  # samples a running chunk may still judge after the stop (of CHUNK)
ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def cluster():
    """A 2-worker LocalCluster for this module, closed (its processes killed) at the end."""
    with open_executor(ExecutorOptions(kind="dask", workers=2)) as executor:
        yield executor


@dataclasses.dataclass(frozen=True)
class _StableLoop:
    nan_above: bool = False
    parent_pid: int = 0  # nonzero: build() raises in any other process

    def build(self):
        if self.parent_pid and os.getpid() != self.parent_pid:
            raise RuntimeError("this factory builds only in the parent")
        controller = _NanAbove() if self.nan_above else MatrixGain(np.array([[-1.0]]))
        return assemble_closed_loop(_decay(), controller)


@dataclasses.dataclass(frozen=True)
class _SlowJudge:
    """Sleeps SLOW_JUDGE_S on samples from ``slow_from`` on, leaving a marker for each."""

    inner: TrackingJudge
    slow_from: int
    markers: str

    @property
    def metric_names(self):
        return self.inner.metric_names

    def __call__(self, record):
        if record.index >= self.slow_from:
            (Path(self.markers) / f"judged-{record.index}").touch()
            time.sleep(SLOW_JUDGE_S)
        return self.inner(record)


def _assert_same(result, expected) -> None:
    np.testing.assert_array_equal(result.metrics, expected.metrics)
    np.testing.assert_array_equal(result.final_states, expected.final_states)
    assert result.verdicts.tolist() == expected.verdicts.tolist()


@pytest.mark.timeout(HANG_GUARD_S)
def test_the_pendulum_on_a_local_cluster_equals_the_local_pool_bit_for_bit():
    reference = paper_reference("pendulum_swing_up")
    plant = Pendulum(PendulumParameters(), 5.0)
    tracker = design_two_stage_tracker(plant, reference, TwoStageTrackerOptions(
        Q=np.diag([10.0, 1.0]), R=np.array([[20.0]]), goal_input=[0.0]))
    factory = TrackingClosedLoopFactory(plant=plant, tracker=tracker)
    judge = TrackingJudge.for_tracker(tracker, TOLERANCE)
    samples = samples_around_reference(reference, 0.5, 24, np.random.default_rng(7),
                                       end_time=reference.t_f + 1.0, random_start_time=True)
    local = run_monte_carlo(factory, judge, samples,
                            MonteCarloOptions(workers=2, chunk_size=7, keep_trajectories=3))
    # the cluster starts after the local pool's forks, and is stopped by this test
    with open_executor(ExecutorOptions(kind="dask", workers=2)) as cluster:
        dask_result = run_monte_carlo(factory, judge, samples,
                                      MonteCarloOptions(chunk_size=5, keep_trajectories=3),
                                      executor=cluster)
    assert dask_result.backend == "dask LocalCluster (2 workers x 1 thread)"
    assert dask_result.workers == 2 and dask_result.num_errors == 0
    _assert_same(dask_result, local)
    assert [r.index for r in dask_result.trajectories] == [0, 1, 2]
    for a, b in zip(local.trajectories, dask_result.trajectories, strict=True):
        np.testing.assert_array_equal(a.signals["state"].values, b.signals["state"].values)
    assert local.success_rate > 0.5


@pytest.mark.timeout(HANG_GUARD_S)
def test_a_judge_that_raises_on_one_sample_loses_nothing_else(cluster):
    result = run_monte_carlo(_StableLoop(), _RaisingJudge(_judge(), victim=3), _samples(10),
                             _options(), executor=cluster)
    assert [e.index for e in result.errors] == [3]
    assert result.errors[0].stage == STAGE_JUDGE
    assert "divided by zero" in result.errors[0].message
    assert np.all(np.delete(result.verdicts, 3) == SUCCESS)


@pytest.mark.timeout(HANG_GUARD_S)
def test_a_worker_killed_once_is_retried_and_nothing_is_lost(cluster, tmp_path):
    samples = _samples(12)
    clean = run_monte_carlo(_StableLoop(), _judge(), samples, _options(),
                            executor=InProcessExecutor())  # no fork beside the cluster's threads
    judge = _KillingJudge(_judge(), victim=4, markers=str(tmp_path), times=1)
    result = run_monte_carlo(_StableLoop(), judge, samples, _options(), executor=cluster)
    assert len(list(tmp_path.glob("kill-*"))) == 1  # it really died once
    assert result.num_errors == 0
    _assert_same(result, clean)


@pytest.mark.timeout(HANG_GUARD_S)
def test_a_sample_that_kills_its_worker_twice_is_an_error_and_the_rest_is_kept(cluster,
                                                                               tmp_path):
    judge = _KillingJudge(_judge(), victim=7, markers=str(tmp_path), times=2)
    result = run_monte_carlo(_StableLoop(), judge, _samples(12), _options(), executor=cluster)
    assert len(list(tmp_path.glob("kill-*"))) == 2
    assert [e.index for e in result.errors] == [7]
    error = result.errors[0]
    assert error.stage == STAGE_WORKER and error.seed == 107
    assert "retried alone" in error.message
    assert result.verdicts[7] == ERROR
    assert np.all(np.delete(result.verdicts, 7) == SUCCESS)


@pytest.mark.timeout(HANG_GUARD_S)
def test_a_run_stuck_inside_drake_is_killed_and_recorded(cluster):
    result = run_monte_carlo(_StableLoop(nan_above=True), _judge(), _samples(9, bad=(5,)),
                             _options(run_wall_budget_s=0.3), executor=cluster)
    assert [e.index for e in result.errors] == [5]
    assert result.errors[0].stage == STAGE_BUDGET
    assert "stuck inside the simulator: its Dask worker was killed" in result.errors[0].message
    assert np.all(np.delete(result.verdicts, 5) == SUCCESS)


@pytest.mark.timeout(HANG_GUARD_S)
def test_a_judge_that_hangs_is_killed_and_blamed_on_the_judge(cluster):
    start = time.perf_counter()
    judge = _HangingJudge(_judge(), victim=4, seconds=HANG_GUARD_S)
    result = run_monte_carlo(_StableLoop(), judge, _samples(9), _options(run_wall_budget_s=0.3),
                             executor=cluster)
    assert time.perf_counter() - start < HANG_GUARD_S / 4  # killed, not waited for
    assert [(e.index, e.stage, e.exception_type) for e in result.errors] == \
        [(4, STAGE_JUDGE, JUDGE_OVERRUN)]
    assert "the judge was still going" in result.errors[0].message
    assert "its Dask worker was killed" in result.errors[0].message
    assert np.all(np.delete(result.verdicts, 4) == SUCCESS)


@pytest.mark.timeout(HANG_GUARD_S)
def test_a_judge_raising_keyboard_interrupt_on_a_worker_is_its_samples_judge_error(cluster):
    try:
        result = run_monte_carlo(_StableLoop(), _InterruptingJudge(_judge(), victim=4),
                                 _samples(9), _options(), executor=cluster)
    except MonteCarloInterrupted as interrupted:
        pytest.fail(f"the judge's own KeyboardInterrupt stopped the batch: {interrupted}")
    assert not result.interrupted
    assert [(e.index, e.stage, e.exception_type) for e in result.errors] == \
        [(4, STAGE_JUDGE, "KeyboardInterrupt")]
    assert np.all(np.delete(result.verdicts, 4) == SUCCESS)


@pytest.mark.timeout(HANG_GUARD_S)
def test_with_dasks_own_reruns_the_rerun_skips_the_stuck_sample():
    # an existing cluster keeps Dask's default allowed-failures (3): Dask reruns the chunk
    # itself after the watchdog's kill, and the rerun records the marked sample
    with dask.config.set({"distributed.scheduler.allowed-failures": 3}):
        local = LocalCluster(n_workers=2, threads_per_worker=1,
                             dashboard_address=LOCAL_CLUSTER_HTTP)
    with DaskExecutor(Client(local, set_as_default=False), cluster=local) as executor:
        result = run_monte_carlo(_StableLoop(nan_above=True), _judge(), _samples(9, bad=(4,)),
                                 _options(run_wall_budget_s=0.3), executor=executor)
    assert [(e.index, e.stage) for e in result.errors] == [(4, STAGE_BUDGET)]
    assert np.all(np.delete(result.verdicts, 4) == SUCCESS)


@pytest.mark.timeout(HANG_GUARD_S)
def test_a_closed_loop_that_does_not_build_on_a_worker_raises(cluster):
    with pytest.raises(ClosedLoopBuildError, match="builds only in the parent"):
        run_monte_carlo(_StableLoop(parent_pid=os.getpid()), _judge(), _samples(6), _options(),
                        executor=cluster)


@pytest.mark.timeout(HANG_GUARD_S)
def test_a_cluster_without_workers_records_errors_instead_of_waiting_for_ever():
    local = LocalCluster(n_workers=0, dashboard_address=LOCAL_CLUSTER_HTTP)
    with DaskExecutor(Client(local, set_as_default=False), worker_wait_s=1.0,
                      cluster=local) as executor:
        start = time.perf_counter()
        result = run_monte_carlo(_StableLoop(), _judge(), _samples(5), _options(),
                                 executor=executor)
    assert time.perf_counter() - start < HANG_GUARD_S / 4
    assert result.num_errors == 5 and {e.exception_type for e in result.errors} == {"NotRun"}
    assert "no worker for 1 s" in result.errors[0].message


@pytest.mark.timeout(HANG_GUARD_S)
def test_an_interrupted_batch_stops_the_chunks_running_on_the_cluster(cluster, tmp_path):
    # samples 0..19 are quick, 20..59 take SLOW_JUDGE_S each: the chunk 20..39 is running when
    # the first chunk's result interrupts the batch, and the next one may have started
    judge = _SlowJudge(_judge(), slow_from=CHUNK, markers=str(tmp_path))

    def interrupt(label, done, total):
        if done:
            raise KeyboardInterrupt

    with pytest.raises(MonteCarloInterrupted) as info:
        run_monte_carlo(_StableLoop(), judge, _samples(3 * CHUNK), _options(chunk_size=CHUNK),
                        progress=interrupt, executor=cluster)
    assert info.value.partial.interrupted
    time.sleep(CHUNK * SLOW_JUDGE_S + 1.0)  # what a running chunk needs to finish unstopped
    judged = sorted(int(p.name.split("-")[1]) for p in tmp_path.glob("judged-*"))
    # a running chunk judges its current sample and those it starts before its worker reads
    # the flag (every STOP_POLL_S = 0.5 s, ~2 samples); unstopped it would judge all CHUNK
    for chunk in (range(CHUNK, 2 * CHUNK), range(2 * CHUNK, 3 * CHUNK)):
        started = [index for index in judged if index in chunk]
        assert len(started) <= STOPPED_WITHIN, f"a chunk went on after the stop: {judged}"
    again = run_monte_carlo(_StableLoop(), _judge(), _samples(6), _options(), executor=cluster)
    assert np.all(again.verdicts == SUCCESS)  # the cluster is free for the next batch


INTERRUPT_SCRIPT = '''
import signal
import sys

# A terminal's Ctrl-C: Python's handler even when this test runs as a background job,
# whose children inherit SIGINT ignored (then Ctrl-C never reaches a KeyboardInterrupt)
signal.signal(signal.SIGINT, signal.default_int_handler)

import numpy as np

from diagrams.tracking_judge import TrackingJudge
from diagrams.monte_carlo import MonteCarloOptions, MonteCarloSamples, run_monte_carlo
from interrupt_me_parts import Stuck  # the workers import it (a __main__ class would not do)
from systems.errors import MonteCarloInterrupted
from systems.executors import ExecutorOptions, open_executor

if __name__ == "__main__":
    samples = MonteCarloSamples(np.ones((8, 1)), np.zeros(8), np.full(8, 5.0), np.arange(8))
    options = MonteCarloOptions(chunk_size=1, run_wall_budget_s=600.0)
    try:
        with open_executor(ExecutorOptions(kind="dask", workers=2)) as executor:
            run_monte_carlo(Stuck(sys.argv[1]), TrackingJudge(np.zeros(1), 1e-2), samples,
                            options, executor=executor)
    except MonteCarloInterrupted as interrupted:
        partial = interrupted.partial
        print("interrupted", partial.num_runs, partial.interrupted,
              {e.stage for e in partial.errors}, flush=True)
        sys.exit(3)
    print("not interrupted", flush=True)
'''

INTERRUPT_PARTS = '''
import os
from pathlib import Path

import numpy as np
from pydrake.systems.framework import LeafSystem

from diagrams.closed_loop import assemble_closed_loop
from systems.box import Box
from systems.plants import Plant


def decay(x, u):
    return [-x[0] + u[0]]


class NanController(LeafSystem):  # a NaN input: Drake loops for ever inside one step
    def __init__(self):
        super().__init__()
        self.DeclareVectorInputPort("x", 1)
        self.DeclareVectorOutputPort("u", 1, lambda context, out: out.SetAtIndex(0, np.nan))


class Stuck:
    def __init__(self, markers):
        self.markers = markers

    def build(self):
        (Path(self.markers) / f"built-{os.getpid()}").touch()
        plant = Plant("decay", decay, ("x",), ("u",), Box([-np.inf], [np.inf]))
        return assemble_closed_loop(plant, NanController())
'''


@pytest.mark.timeout(HANG_GUARD_S)
def test_ctrl_c_stops_a_local_cluster_stuck_inside_drake_promptly(tmp_path):
    (tmp_path / "interrupt_me.py").write_text(INTERRUPT_SCRIPT)
    (tmp_path / "interrupt_me_parts.py").write_text(INTERRUPT_PARTS)
    markers = tmp_path / "markers"
    markers.mkdir()
    child = subprocess.Popen(
        [sys.executable, str(tmp_path / "interrupt_me.py"), str(markers)], cwd=ROOT,
        start_new_session=True, env={**os.environ, "PYTHONPATH": f"{ROOT}:{tmp_path}"},
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        builders = _wait_for_builds(markers, child.pid, 3, HANG_GUARD_S / 3)
        time.sleep(1.0)  # let the workers enter the endless step
        workers = _descendants(child.pid)
        assert len(workers) >= 2 and all(_alive(pid) for pid in builders - {child.pid})
        interrupted_at = time.perf_counter()
        os.killpg(child.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
        out, err = child.communicate(timeout=HANG_GUARD_S / 3)
    finally:
        if child.poll() is None:
            os.killpg(child.pid, signal.SIGKILL)
    assert time.perf_counter() - interrupted_at < 15.0, "Ctrl-C took too long"
    assert child.returncode == 3, err
    assert out.startswith("interrupted 8 True {'interrupted'}")
    time.sleep(1.0)
    assert not any(_alive(pid) for pid in workers), "a Dask worker outlived the batch"


def _wait_for_builds(markers: Path, parent: int, count: int, timeout: float) -> set[int]:
    """Pids that built the closed loop: the parent (fail-fast build) and each worker."""
    deadline = time.perf_counter() + timeout
    while time.perf_counter() < deadline:
        pids = {int(p.name.split("-")[1]) for p in markers.glob("built-*")}
        if len(pids) >= count:
            return pids
        time.sleep(0.05)
    raise AssertionError(f"process {parent} and its workers never built {count} closed loops")


def _descendants(parent: int) -> set[int]:
    """Live (not zombie) descendants of ``parent``."""
    children: dict[int, set[int]] = {}
    for status in Path("/proc").glob("[0-9]*/status"):
        try:
            text = status.read_text()
        except OSError:
            continue
        fields = dict(line.split(":\t", 1) for line in text.splitlines() if ":\t" in line)
        if not fields.get("State", "Z").startswith("Z"):
            children.setdefault(int(fields.get("PPid", "0")), set()).add(int(status.parent.name))
    found, frontier = set(), {parent}
    while frontier:
        frontier = set().union(*(children.get(pid, set()) for pid in frontier)) - found
        found |= frontier
    return found


@pytest.mark.timeout(HANG_GUARD_S)
def test_a_factory_the_workers_cannot_import_fails_fast_naming_the_cause(cluster, tmp_path,
                                                                        monkeypatch):
    # the workers were spawned before this module existed on the path: they cannot import it
    (tmp_path / "only_in_the_parent.py").write_text(
        "from tests.diagrams.monte_carlo.test_dask_backend import _StableLoop\n\n\n"
        "class ParentOnly(_StableLoop):\n    pass\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    from only_in_the_parent import ParentOnly

    with pytest.raises(ClosedLoopBuildError, match="could not unpickle.*only_in_the_parent"):
        run_monte_carlo(ParentOnly(), _judge(), _samples(4), _options(), executor=cluster)


@pytest.mark.timeout(HANG_GUARD_S)
def test_a_bare_client_executor_takes_the_generic_path_with_the_same_result(cluster):
    expected = run_monte_carlo(_StableLoop(), _judge(), _samples(8), _options(),
                               executor=InProcessExecutor())
    bare = cluster.client.get_executor()
    result = run_monte_carlo(_StableLoop(), _judge(), _samples(8), _options(), executor=bare)
    assert result.backend == "ClientExecutor" and result.workers == 0
    _assert_same(result, expected)
