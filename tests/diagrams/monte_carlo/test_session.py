"""One session, many runs: the run budget stops what would stall a batch, errors become records."""

import dataclasses
import time

import numpy as np
import pytest
from pydrake.systems.primitives import MatrixGain

from diagrams.closed_loop import assemble_closed_loop
from diagrams.monte_carlo.inputs import MonteCarloOptions, MonteCarloSamples
from diagrams.monte_carlo.records import ERROR, FAILURE, STAGE_BUDGET, STAGE_SIMULATE, SUCCESS
from diagrams.monte_carlo.session import (
    SimulationSession,
    build_closed_loop,
    cached_session,
    simulate_chunk,
)
from diagrams.tracking_judge import TrackingJudge
from systems.box import Box
from systems.errors import ClosedLoopBuildError
from systems.plants import Plant

pytestmark = pytest.mark.timeout(300)  # a hang guard: a regression fails, CI does not stall

HANG_GUARD_S = 120
BUDGET_S = 0.3
BUDGET_OVERRUN_S = 5.0  # the monitor stops a run within a few steps of its budget


@dataclasses.dataclass(frozen=True)
class _Linear:
    """x' = a x + u with u = -k x: stable for k > a, diverging (exponentially) for k < a."""

    a: float = 1.0
    k: float = 0.0

    def build(self):
        plant = Plant("linear", lambda x, u: [self.a * x[0] + u[0]], ("x",), ("u",),
                      Box([-np.inf], [np.inf]))
        return assemble_closed_loop(plant, MatrixGain(np.array([[-self.k]])))


def _session(factory=None, **options) -> SimulationSession:
    return SimulationSession(factory or _Linear(), MonteCarloOptions(**options))


@pytest.mark.timeout(HANG_GUARD_S)
def test_a_diverging_run_stops_at_the_state_bound_as_a_failure():
    # x' = x from 1: error control needs ~1e17 steps to reach t = 50; the bound stops it
    record, error = _session(state_bound=1e6).run(0, [1.0], 0.0, 50.0, 7)
    assert error is None
    assert "left |x|_inf <= 1e+06" in record.failure
    assert record.end_time < 20.0 and abs(record.final_state[0]) > 1e6


@pytest.mark.timeout(HANG_GUARD_S)
def test_a_run_that_would_take_for_ever_stops_at_its_wall_clock_budget():
    session = _session(state_bound=np.inf, run_wall_budget_s=BUDGET_S)
    start = time.perf_counter()
    record, error = session.run(3, [1.0], 0.0, 600.0, 9)
    assert time.perf_counter() - start < BUDGET_S + BUDGET_OVERRUN_S
    assert error.stage == STAGE_BUDGET and error.index == 3 and error.seed == 9
    assert "wall-clock budget of 0.3 s" in error.message
    assert record.end_time < 600.0


def test_drake_system_exit_on_a_nan_start_time_is_a_record_not_a_crash():
    # MonteCarloSamples refuses NaN times; the session survives them anyway
    record, error = _session().run(0, [1.0], np.nan, 1.0, 0)
    assert error.stage == STAGE_SIMULATE and error.exception_type == "SystemExit"
    assert record.failure.startswith("SystemExit")


def test_a_non_finite_state_set_directly_is_a_record():
    record, error = _session().run(0, [np.nan], 0.0, 1.0, 0)
    assert error.stage == STAGE_SIMULATE and "not finite" in error.message


def test_runs_do_not_depend_on_the_runs_before_them():
    session = _session(factory=_Linear(a=-1.0, k=1.0))
    first, _ = session.run(0, [1.0], 0.0, 2.0, 0)
    session.run(1, [5.0], 0.5, 3.0, 0)
    again, _ = session.run(0, [1.0], 0.0, 2.0, 0)
    np.testing.assert_array_equal(first.signals["state"].values, again.signals["state"].values)
    np.testing.assert_allclose(first.final_state, [np.exp(-4.0)], rtol=1e-3)


def test_a_chunk_gives_every_sample_a_verdict():
    samples = MonteCarloSamples([[1.0], [1.0], [1.0]], [0.0, 0.0, 0.0], [5.0, 5.0, 0.5],
                                [1, 2, 3])
    judge = TrackingJudge(np.zeros(1), 1e-2)
    chunk = _session(factory=_Linear(a=-1.0, k=1.0)).run_chunk(judge, samples, 10)
    assert chunk.first_index == 10 and chunk.verdicts.tolist() == [SUCCESS, SUCCESS, FAILURE]
    diverging = _session(state_bound=10.0).run_chunk(judge, samples, 0)
    assert diverging.verdicts.tolist() == [FAILURE, FAILURE, FAILURE]
    assert all("state_bound" in f for f in diverging.failures[:2])
    assert ERROR not in diverging.verdicts


def test_the_unit_of_work_reuses_its_session_per_key():
    samples = MonteCarloSamples([[1.0]], [0.0], [1.0], [0])
    judge, options = TrackingJudge(np.zeros(1), 1e-2), MonteCarloOptions()
    keyed = [simulate_chunk(_Linear(-1.0, 1.0), judge, samples, options, 0, "batch-1")
             for _ in range(2)]
    plain = simulate_chunk(_Linear(-1.0, 1.0), judge, samples, options)
    np.testing.assert_array_equal(keyed[0].metrics, plain.metrics)
    np.testing.assert_array_equal(keyed[1].metrics, plain.metrics)
    session = cached_session("batch-1", _Linear(), options)  # built for batch-1 above
    assert session is cached_session("batch-1", _Linear(5.0), options)
    assert cached_session("batch-2", _Linear(), options) is not session


def test_a_factory_without_build_or_returning_no_loop_is_named():
    with pytest.raises(ClosedLoopBuildError, match="has no build"):
        build_closed_loop(object())

    class _Wrong:
        def build(self):
            return 42

    with pytest.raises(ClosedLoopBuildError, match="returned int, not a ClosedLoop"):
        build_closed_loop(_Wrong())
