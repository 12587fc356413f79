"""Any concurrent.futures executor runs the same pure unit of work and gives the same result."""

import dataclasses
import multiprocessing
import os
from concurrent.futures import Executor, Future, ProcessPoolExecutor, ThreadPoolExecutor
from concurrent.futures.process import BrokenProcessPool

import numpy as np
import pytest
from pydrake.systems.primitives import MatrixGain

from diagrams.closed_loop import assemble_closed_loop
from diagrams.monte_carlo import MonteCarloOptions, MonteCarloSamples, run_monte_carlo
from diagrams.monte_carlo.records import STAGE_INTERRUPTED, STAGE_JUDGE, STAGE_WORKER, SUCCESS
from diagrams.monte_carlo.session import JUDGE_OVERRUN
from diagrams.tracking_judge import TrackingJudge
from systems.box import Box
from systems.errors import ClosedLoopBuildError, MonteCarloInterrupted, ParameterTypeError
from systems.executors import InProcessExecutor
from systems.plants import Plant
from tests.diagrams.monte_carlo.fault_loops import CtrlCJudge, HangingJudge, InterruptingJudge

pytestmark = pytest.mark.timeout(300)  # a hang guard: a regression fails, CI does not stall

HANG_GUARD_S = 120


@dataclasses.dataclass(frozen=True)
class _Decay:
    parent_pid: int = 0  # nonzero: build() raises in any other process

    def build(self):
        if self.parent_pid and os.getpid() != self.parent_pid:
            raise RuntimeError("this factory builds only in the parent")
        plant = Plant("decay", _decay, ("x",), ("u",), Box([-np.inf], [np.inf]))
        return assemble_closed_loop(plant, MatrixGain(np.array([[-1.0]])))


def _decay(x, u):
    return [-x[0] + u[0]]


def _samples(count: int = 10) -> MonteCarloSamples:
    return MonteCarloSamples(np.linspace(-2.0, 2.0, count)[:, None], np.zeros(count),
                             np.full(count, 5.0), np.arange(count))


JUDGE = TrackingJudge(np.zeros(1), 1e-2)
OPTIONS = MonteCarloOptions(workers=2, chunk_size=3)


class _BreaksAfter(Executor):
    """Runs the first ``good`` calls in process, then behaves like a broken process pool."""

    def __init__(self, good: int):
        self.good, self.inner = good, InProcessExecutor()

    def submit(self, fn, /, *args, **kwargs):
        if self.good > 0:
            self.good -= 1
            return self.inner.submit(fn, *args, **kwargs)
        future = Future()
        future.set_exception(BrokenProcessPool("a worker died"))
        return future


@pytest.mark.slow
@pytest.mark.timeout(HANG_GUARD_S)
def test_every_executor_gives_the_default_pools_result():
    expected = run_monte_carlo(_Decay(), JUDGE, _samples(), OPTIONS)
    # forkserver: a fork-context pool would fork after starting its own manager thread
    context = multiprocessing.get_context("forkserver")
    with ProcessPoolExecutor(2, mp_context=context) as pool, ThreadPoolExecutor(2) as threads:
        for executor in (InProcessExecutor(), pool, threads):
            result = run_monte_carlo(_Decay(), JUDGE, _samples(), OPTIONS, executor=executor)
            assert result.backend == type(executor).__name__ and result.workers == 0
            np.testing.assert_array_equal(result.metrics, expected.metrics)
            np.testing.assert_array_equal(result.final_states, expected.final_states)
            assert result.verdicts.tolist() == expected.verdicts.tolist()


@pytest.mark.slow
@pytest.mark.timeout(HANG_GUARD_S)
def test_a_build_failure_in_an_executors_worker_raises():
    # (under fork a worker inherits the parent's built session and never builds)
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(2, mp_context=context) as pool:
        with pytest.raises(ClosedLoopBuildError, match="builds only in the parent"):
            run_monte_carlo(_Decay(os.getpid()), JUDGE, _samples(), OPTIONS, executor=pool)


def test_a_broken_executor_keeps_what_finished_and_records_the_rest():
    result = run_monte_carlo(_Decay(), JUDGE, _samples(10), OPTIONS, executor=_BreaksAfter(2))
    assert np.all(result.verdicts[:6] == SUCCESS)
    assert [e.index for e in result.errors] == [6, 7, 8, 9]
    assert {e.stage for e in result.errors} == {STAGE_WORKER}
    assert "the executor broke" in result.errors[0].message


def test_an_executor_must_be_an_executor():
    with pytest.raises(ParameterTypeError, match="executor"):
        run_monte_carlo(_Decay(), JUDGE, _samples(), OPTIONS, executor="threads")


@pytest.mark.timeout(HANG_GUARD_S)
def test_in_process_a_judge_that_returns_after_the_kill_time_is_a_judge_error():
    # no watchdog can stop it here; once it returns it is what the pool would have made of it
    options = dataclasses.replace(OPTIONS, run_wall_budget_s=0.3)  # killed after 2.3 s
    judge = HangingJudge(JUDGE, victim=4, seconds=2.6)
    result = run_monte_carlo(_Decay(), judge, _samples(9), options, executor=InProcessExecutor())
    assert [(e.index, e.stage, e.exception_type) for e in result.errors] == \
        [(4, STAGE_JUDGE, JUDGE_OVERRUN)]
    assert "the judge was still going after 2.6 s" in result.errors[0].message
    assert np.all(np.delete(result.verdicts, 4) == SUCCESS)


@pytest.mark.parametrize("executor", [InProcessExecutor(), ThreadPoolExecutor(2)],
                         ids=["in-process", "threads"])
def test_a_judge_raising_keyboard_interrupt_itself_is_its_samples_judge_error(executor):
    with executor:
        try:
            result = run_monte_carlo(_Decay(), InterruptingJudge(JUDGE, victim=4), _samples(9),
                                     OPTIONS, executor=executor)
        except MonteCarloInterrupted as interrupted:
            pytest.fail(f"the judge's own KeyboardInterrupt stopped the batch: {interrupted}")
    assert not result.interrupted
    assert [(e.index, e.stage, e.exception_type) for e in result.errors] == \
        [(4, STAGE_JUDGE, "KeyboardInterrupt")]
    assert "raised KeyboardInterrupt itself" in result.errors[0].message
    assert np.all(np.delete(result.verdicts, 4) == SUCCESS)


@pytest.mark.timeout(HANG_GUARD_S)
def test_in_process_ctrl_c_stops_the_batch_and_keeps_the_chunks_that_finished():
    # chunks of 3: samples 0..5 have finished when Ctrl-C arrives during the judge of sample 7
    with pytest.raises(MonteCarloInterrupted, match="interrupted after 6 of 12") as info:
        run_monte_carlo(_Decay(), CtrlCJudge(JUDGE, victim=7), _samples(12), OPTIONS,
                        executor=InProcessExecutor())
    partial = info.value.partial
    assert partial.interrupted
    assert np.all(partial.verdicts[:6] == SUCCESS)
    assert [e.index for e in partial.errors] == list(range(6, 12))
    assert {e.stage for e in partial.errors} == {STAGE_INTERRUPTED}
