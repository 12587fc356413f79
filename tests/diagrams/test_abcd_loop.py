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
)
from diagrams.disturbance import BoundedDisturbance
from diagrams.monte_carlo import MonteCarloOptions, MonteCarloSamples, run_monte_carlo
from systems.abcd import (
    AbstractionOptions,
    Controller,
    GrowthBound,
    UniformGrid,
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
