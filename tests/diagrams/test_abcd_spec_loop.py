"""The Drake closed loop of an automaton-carrying controller, judged on the specification itself."""

import numpy as np
import pytest

from diagrams.abcd_spec_loop import (
    AUTOMATON_SIGNAL,
    ProductClosedLoopFactory,
    SpecificationJudge,
)
from diagrams.disturbance import BoundedDisturbance
from diagrams.monte_carlo import MonteCarloOptions, MonteCarloSamples, run_monte_carlo
from systems.abcd import (
    AbstractionOptions,
    GrowthBound,
    ProductController,
    Region,
    UniformGrid,
    compute_abstraction,
    recurrence,
    sequence,
    solve_specification,
)
from systems.box import Box
from systems.errors import ParameterError
from systems.plants.plant import Plant

TAU = 0.125
W = np.array([0.05, 0.05])
A = Region("A", (Box([0.0, 0.7], [0.3, 1.0]),))
B = Region("B", (Box([0.7, 0.0], [1.0, 0.3]),))
O = Region("O", (Box([0.4, 0.3], [0.6, 0.7]),), cover="meeting")


def _field(x, u):
    return [u[0], u[1]]


def _no_growth(u, box):
    return np.zeros((2, 2))


def make_plant() -> Plant:
    """x' = u + w on the unit square; module-level callables, so it pickles."""
    return Plant("integrator_2d", _field, ("x", "y"), ("vx", "vy"), Box([-1.0, -1.0],
                 [1.0, 1.0]), Box([0.0, 0.0], [1.0, 1.0]), growth_bound=_no_growth)


@pytest.fixture(scope="module")
def abstraction():
    grid = UniformGrid.from_box(Box([0.0, 0.0], [1.0, 1.0]), [0.1, 0.1])
    g = np.array([-1.0, -0.4, 0.4, 1.0])
    inputs = np.array([[a, b] for a in g for b in g])
    return compute_abstraction(lambda X, U: U.copy(), grid, inputs,
                               GrowthBound(matrix=_no_growth, disturbance_bound=W),
                               AbstractionOptions(tau=TAU))


def _run(abstraction, spec, samples_per_run, runs, w_kind="vertex"):
    c = ProductController.from_synthesis(abstraction, solve_specification(abstraction, spec))
    q0 = c.next_state[c.initial_state]
    winning0 = np.flatnonzero(c.value[q0, np.arange(c.cells.size)] > 0)
    rng = np.random.default_rng(3)
    pick = rng.choice(winning0, size=runs, replace=False)
    x0 = c.grid.centers(c.cells[pick])
    samples = MonteCarloSamples(x0, np.zeros(runs), np.full(runs, samples_per_run * TAU),
                                rng.integers(0, 2**31 - 1, size=runs))
    factory = ProductClosedLoopFactory(make_plant(), c, BoundedDisturbance(W, TAU, w_kind))
    judge = SpecificationJudge.for_controller(c, spec)
    result = run_monte_carlo(factory, judge, samples, MonteCarloOptions(
        workers=1, max_step_size=TAU / 5, keep_trajectories=runs))
    return c, judge, result


@pytest.mark.slow
def test_sequence_closed_loop_meets_the_specification(abstraction):
    spec = sequence([A, B], avoid=[O])
    c, judge, result = _run(abstraction, spec, 30, 6)
    assert result.success_rate == 1.0
    first = result.metric("first_acceptance")
    assert np.all(first <= result.metric("value_at_start"))
    for record in result.trajectories:  # the LeafSystem's q walked 0/1 -> 1 -> 2
        q = record.signals[AUTOMATON_SIGNAL].values.reshape(-1)
        assert q[-1] == 2 and np.all(np.diff(q) >= 0)


@pytest.mark.slow
def test_patrol_closed_loop_keeps_visiting(abstraction):
    spec = recurrence([A, B], avoid=[O])
    c, judge, result = _run(abstraction, spec, 4 * judge_bound(abstraction, spec), 4,
                            "uniform")
    assert result.success_rate == 1.0
    assert np.all(result.metric("acceptances") >= 3)
    assert np.all(result.metric("sampled_guarantee_met") == 1.0)


def judge_bound(abstraction, spec):
    c = ProductController.from_synthesis(abstraction, solve_specification(abstraction, spec))
    return SpecificationJudge.for_controller(c, spec).round_bound


def test_judge_reads_the_trajectory_not_the_automaton(abstraction):
    from diagrams.monte_carlo.records import LoggedSignal, RunRecord

    spec = sequence([A, B], avoid=[O])
    c = ProductController.from_synthesis(abstraction, solve_specification(abstraction, spec))
    judge = SpecificationJudge.for_controller(c, spec)
    times = np.arange(4) * TAU
    # A controller claiming q = 2 at once while the state only went to B: not met.
    x = np.array([[0.85, 0.85, 0.85, 0.85], [0.5, 0.3, 0.15, 0.15]])
    signals = {"state": LoggedSignal(times, x), "status": LoggedSignal(times, np.zeros((1, 4))),
               "value": LoggedSignal(times, np.full((1, 4), 10.0)),
               AUTOMATON_SIGNAL: LoggedSignal(times, np.full((1, 4), 2.0))}
    verdict = judge(RunRecord(0, 0.0, times[-1], x[:, 0], x[:, -1], signals))
    assert not verdict.success
    assert np.isnan(verdict.metrics[0])
    with pytest.raises(ParameterError, match="not the controller's"):
        SpecificationJudge.for_controller(c, recurrence([A, B]))
