"""Closed loop of a lookup controller with a Drake plant, disturbance sources, Monte-Carlo reuse."""


import numpy as np
import pytest
from pydrake.common import RandomGenerator
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from diagrams.abcd_loop import (
    AbcdClosedLoopFactory,
    AbcdJudge,
    CellRegion,
    build_abcd_closed_loop,
    verdict_label,
)
from diagrams.disturbance import BoundedDisturbance
from diagrams.monte_carlo import MonteCarloOptions, MonteCarloSamples, run_monte_carlo
from systems.abcd import (
    AbstractionOptions,
    Controller,
    GrowthBound,
    PlantAbstractionOptions,
    UniformGrid,
    abstract_plant,
    compute_abstraction,
    solve_reach,
)
from systems.box import Box
from systems.errors import ParameterError
from systems.plants.plant import Plant

W = 0.1
TAU = 0.125


def _line_field(x, u):
    return [u[0]]


def _no_growth(u, box):
    return np.zeros((1, 1))


def make_line_plant() -> Plant:
    """x' = u on a line; module-level callables, so the plant pickles."""
    return Plant("line", _line_field, ("x",), ("u",), Box([-1.0], [1.0]),
                 growth_bound=_no_growth)


@pytest.fixture(scope="module")
def line_setup():
    grid = UniformGrid.from_box(Box([0.0], [1.0]), [0.1])
    growth = GrowthBound(matrix=lambda u, box: np.zeros((1, 1)),
                         disturbance_bound=np.array([W]))
    a = compute_abstraction(lambda X, U: U.copy(), grid, np.array([[-1.0], [0.0], [1.0]]),
                            growth, AbstractionOptions(tau=TAU))
    target = np.zeros(11, dtype=bool)
    target[[9, 10]] = True
    return grid, target, Controller.from_synthesis(a, solve_reach(a, target))


def test_input_is_held_between_samples_and_goal_reached(line_setup):
    grid, target, controller = line_setup
    loop = build_abcd_closed_loop(make_line_plant(), controller)
    simulator = Simulator(loop.diagram)
    context = simulator.get_mutable_context()
    loop.set_state(context, [0.02])
    simulator.AdvanceTo(1.2)
    log = loop.input_logger.FindLog(context)
    times, u = log.sample_times(), log.data()[0]
    # A step's log holds the value before that time's discrete update: a change between
    # logged times t_k and t_{k+1} happened at the sample t_k.
    changes = times[:-1][np.abs(np.diff(u)) > 0]
    assert changes.size >= 1
    phase = changes / TAU
    np.testing.assert_allclose(phase, np.round(phase), atol=1e-9)
    assert target[grid.point_to_flat(loop.get_state(context)[None, :])[0]]


@pytest.mark.parametrize("kind", ["uniform", "vertex"])
def test_disturbance_is_bounded_piecewise_constant(kind):
    bound = np.array([0.0, 0.3])
    builder = DiagramBuilder()
    source = BoundedDisturbance(bound, 0.1, kind).add_to(builder)
    log = LogVectorOutput(source.get_output_port(0), builder, publish_period=0.05)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    diagram.SetRandomContext(simulator.get_mutable_context(), RandomGenerator(3))
    simulator.AdvanceTo(2.0)
    w = log.FindLog(simulator.get_context()).data()
    assert np.all(w[0] == 0.0)
    assert np.all(np.abs(w[1]) <= 0.3 + 1e-15)
    if kind == "vertex":
        np.testing.assert_allclose(np.abs(w[1]), 0.3)
        assert (w[1] > 0).any() and (w[1] < 0).any()
    with pytest.raises(ParameterError):
        BoundedDisturbance(bound, 0.1, "gaussian")


def test_monte_carlo_from_every_winning_cell(line_setup):
    grid, target, controller = line_setup
    x0 = grid.centers(controller.cells)
    values = controller.lookup(x0)[2]
    rng = np.random.default_rng(4)
    samples = MonteCarloSamples(x0, np.zeros(len(x0)), (values + 1.0) * TAU,
                                rng.integers(0, 2**31 - 1, size=len(x0)))
    factory = AbcdClosedLoopFactory(make_line_plant(), controller,
                                    BoundedDisturbance(np.array([W]), TAU, "vertex"))
    domain = CellRegion(grid, np.ones(grid.num_cells, dtype=bool))
    judge = AbcdJudge(TAU, domain, CellRegion(grid, target))
    result = run_monte_carlo(factory, judge, samples,
                             MonteCarloOptions(workers=1, max_step_size=TAU / 4))
    assert result.success_rate == 1.0
    assert np.all(result.metric("goal_sample") <= values)


def _record(times, states, status=None, value=None, start=0.0):
    from diagrams.monte_carlo.records import LoggedSignal, RunRecord

    states = np.atleast_2d(np.asarray(states, dtype=float))
    status = np.zeros(times.size) if status is None else status
    value = np.full(times.size, 3.0) if value is None else value
    signals = {"state": LoggedSignal(times, states), "status": LoggedSignal(times, status[None]),
               "value": LoggedSignal(times, value[None])}
    return RunRecord(0, start, float(times[-1]), states[:, 0], states[:, -1], signals)


@pytest.fixture
def regions():
    grid = UniformGrid.from_box(Box([0.0], [1.0]), [0.1])
    domain = np.ones(11, dtype=bool)
    goal = np.zeros(11, dtype=bool)
    goal[[8, 9]] = True
    avoid = np.zeros(11, dtype=bool)
    avoid[4] = True
    return CellRegion(grid, domain), CellRegion(grid, goal), CellRegion(grid, avoid)


def test_the_judge_follows_the_specification(regions):
    domain, goal, avoid = regions
    times = np.arange(0, 6) * TAU
    reach_then_drift = _record(times, [[0.5, 0.62, 0.74, 0.86, 0.98, 1.1]])  # goal at sample 3
    reach_then_stay = _record(times, [[0.5, 0.62, 0.74, 0.86, 0.88, 0.87]])
    reach = AbcdJudge(TAU, domain, goal, avoid, "reach")
    stay = AbcdJudge(TAU, domain, goal, avoid, "reach_stay")
    names = reach.metric_names
    # A reach controller promises nothing after the goal: drifting out is no failure.
    verdict = reach(reach_then_drift)
    assert verdict.success and verdict.metrics[names.index("goal_sample")] == 3.0
    assert not stay(reach_then_drift).success
    assert stay(reach_then_drift).metrics[names.index("samples_left_goal")] == 2.0
    assert stay(reach_then_stay).success and reach(reach_then_stay).success
    late = _record(times, [[0.5, 0.55, 0.6, 0.65, 0.7, 0.86]])  # goal at 5 > V(x0) = 3
    assert not reach(late).success
    safe = AbcdJudge(TAU, CellRegion(domain.grid, ~avoid.mask), specification="safe")
    assert safe(_record(times, [[0.5, 0.6, 0.7, 0.6, 0.5, 0.6]])).success
    assert not safe(_record(times, [[0.5, 0.45, 0.4, 0.5, 0.6, 0.6]])).success
    with pytest.raises(ParameterError, match="give goal"):
        AbcdJudge(TAU, domain, specification="reach")


def test_a_crossing_between_samples_is_never_a_success_but_keeps_the_sampled_guarantee(regions):
    domain, goal, avoid = regions
    times = np.array([0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0]) * TAU
    # Samples at 0.35, 0.55, 0.86: the step at t = 0.5 tau is in the avoid cell (0.4).
    record = _record(times, [[0.35, 0.41, 0.55, 0.7, 0.86, 0.87, 0.88]])
    plain = AbcdJudge(TAU, domain, goal, avoid, "reach")
    claimed = AbcdJudge(TAU, domain, goal, avoid, "reach", inter_sample=True)
    names = plain.metric_names
    assert not plain(record).success and not claimed(record).success
    metrics = dict(zip(names, plain(record).metrics, strict=True))
    assert metrics["samples_in_avoid"] == 0.0 and metrics["steps_in_avoid"] == 1.0
    # The sampled controller kept its promise; the inter-sample one broke it.
    assert metrics["sampled_guarantee_met"] == 1.0 and metrics["guarantee_met"] == 1.0
    claimed_metrics = dict(zip(names, claimed(record).metrics, strict=True))
    assert claimed_metrics["sampled_guarantee_met"] == 1.0
    assert claimed_metrics["guarantee_met"] == 0.0
    assert plain.guarantee == "sampled" and claimed.guarantee == "continuous"
    assert metrics["largest_gap_s"] == pytest.approx(0.5 * TAU)
    assert metrics["logged_states"] == 5.0  # up to the goal sample (2)
    # Leaving the domain between samples is no success either.
    inner = CellRegion(domain.grid, np.arange(11) >= 3)
    dip = _record(times, [[0.35, 0.2, 0.55, 0.7, 0.86, 0.87, 0.88]])
    verdict = dict(zip(names, AbcdJudge(TAU, inner, goal, None, "reach")(dip).metrics, strict=True))
    assert not AbcdJudge(TAU, inner, goal, None, "reach")(dip).success
    assert verdict["steps_outside_domain"] == 1.0 and verdict["sampled_guarantee_met"] == 1.0
    clean = _record(times, [[0.35, 0.45, 0.55, 0.7, 0.86, 0.87, 0.88]])
    clean_verdict = AbcdJudge(TAU, inner, goal, None, "reach")(clean)
    assert clean_verdict.success and clean_verdict.metrics[-2:] == (1.0, 1.0)


def test_a_controller_for_another_plant_is_refused_by_the_factory(line_setup):
    from systems.errors import IdentityMismatchError

    _, _, controller = line_setup  # inputs -1, 0, 1
    weak = Plant("line", _line_field, ("x",), ("u",), Box([-0.1], [0.1]),
                 growth_bound=_no_growth)
    with pytest.raises(IdentityMismatchError, match="input box"):
        AbcdClosedLoopFactory(weak, controller)
    with pytest.raises(IdentityMismatchError):
        build_abcd_closed_loop(weak, controller)
    factory = AbcdClosedLoopFactory(weak, controller, allow_identity_mismatch=True)
    assert factory.build().diagram is not None


def test_between_samples_violations_vanish_with_the_option():
    """x' = u jumps a one-cell obstacle between samples unless inter_sample; measured in Drake."""
    grid = UniformGrid.from_box(Box([0.0], [4.0]), [0.1])
    avoid = grid.cells_meeting(Box([2.0], [2.0]))
    target = grid.cells_inside(Box([3.0], [4.0]))
    plant = make_line_plant()
    steps = {}
    for inter in (False, True):
        a = abstract_plant(plant, grid, UniformGrid.from_box(plant.input_box, [1.0]),
                           PlantAbstractionOptions(AbstractionOptions(tau=0.5,
                                                                      inter_sample=inter)),
                           avoid=avoid)
        c = Controller.from_synthesis(a, solve_reach(a, target, avoid=avoid))
        x0 = grid.centers(c.cells[c.value > 0])
        values = c.lookup(x0)[2]
        samples = MonteCarloSamples(x0, np.zeros(len(x0)), (values + 1.0) * c.tau,
                                    np.arange(len(x0)))
        judge = AbcdJudge.for_controller(c, CellRegion(grid, np.ones(grid.num_cells, bool)),
                                         CellRegion(grid, target), CellRegion(grid, avoid))
        result = run_monte_carlo(AbcdClosedLoopFactory(plant, c), judge, samples,
                                 MonteCarloOptions(workers=1, max_step_size=c.tau / 20))
        assert np.all(result.metric("guarantee_met") == 1.0)
        assert np.all(result.metric("sampled_guarantee_met") == 1.0)
        # A run that jumped the obstacle between samples is no success.
        crossed = result.metric("steps_in_avoid") > 0
        np.testing.assert_array_equal(result.success, ~crossed)
        assert np.all(result.metric("largest_gap_s") <= c.tau / 20 + 1e-12)
        steps[inter] = int(result.metric("steps_in_avoid").sum())
    assert steps[False] > 0 and steps[True] == 0


def test_a_caption_tells_a_crossing_between_samples_from_a_broken_sample():
    assert verdict_label("failure", 1.0) == "failure (sampled guarantee met)"
    assert verdict_label("failure", 0.0) == "failure"
    assert verdict_label("success", 1.0) == "success"
    assert verdict_label("error", float("nan")) == "error"
