"""A 4-D point robot (a double integrator in the plane) past two box obstacles.

The sampled guarantee holds at t = k tau only: a sampled controller's runs may
cross an obstacle between samples, and those runs must not be judged a
success; with ``inter_sample=True`` no run crosses. An independent simulation
(the double integrator's closed-form solution under the held input, 200
points per sample) confirms the judge.
"""

import numpy as np
import pytest

from diagrams.abcd_loop import AbcdClosedLoopFactory, AbcdJudge, CellRegion
from diagrams.monte_carlo import MonteCarloOptions, MonteCarloSamples, run_monte_carlo
from systems.abcd import (
    AbstractionOptions,
    Controller,
    PlantAbstractionOptions,
    UniformGrid,
    abstract_plant,
    solve_reach,
)
from systems.box import Box
from systems.plants.plant import Plant

TAU = 0.5
FINE_POINTS = 200
STEPS = 40
OBSTACLES = (Box([0.97, 0.0, -9, -9], [1.03, 0.9, 9, 9]), Box([0.97, 1.3, -9, -9], [1.03, 2, 9, 9]))
GROWTH = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [0, 0, 0, 0], [0, 0, 0, 0.0]])


def _robot_field(x, u):
    return [x[2], x[3], u[0], u[1]]


def _robot_growth(u, box):
    return GROWTH


def make_point_robot() -> Plant:
    return Plant("point_robot", _robot_field, ("px", "py", "vx", "vy"), ("ax", "ay"),
                 Box([-1.0, -1.0], [1.0, 1.0]), growth_bound=_robot_growth)


@pytest.fixture(scope="module")
def robot():
    plant = make_point_robot()
    grid = UniformGrid.from_box(Box([0, 0, -0.8, -0.8], [2, 2, 0.8, 0.8]), [0.1, 0.1, 0.2, 0.2])
    avoid = grid.cells_meeting(OBSTACLES[0]) | grid.cells_meeting(OBSTACLES[1])
    target = grid.cells_inside(Box([1.5, 0, -9, -9], [2, 2, 9, 9]))
    inputs = UniformGrid.from_box(plant.input_box, [0.5, 0.5])
    controllers = {}
    for inter in (False, True):
        options = PlantAbstractionOptions(AbstractionOptions(tau=TAU, inter_sample=inter,
                                                             kernel="numpy"))
        a = abstract_plant(plant, grid, inputs, options, avoid=avoid)
        controllers[inter] = Controller.from_synthesis(a, solve_reach(a, target, avoid=avoid))
    return plant, grid, avoid, target, controllers


def _fine_crossings(controller: Controller, x0: np.ndarray, target: np.ndarray,
                    avoid: CellRegion) -> np.ndarray:
    """Per run, the closed-form states in the avoid cells up to the first goal sample."""
    s = np.linspace(0.0, TAU, FINE_POINTS + 1)[:, None]
    counts = np.zeros(len(x0), dtype=int)
    for run, x in enumerate(x0):
        for _ in range(int(controller.lookup(x[None])[2][0]) + 1):
            if target[controller.grid.point_to_flat(x[None])[0]]:
                break
            u = controller.lookup(x[None])[0][0]
            p = x[:2] + x[2:] * s + 0.5 * u * s**2
            v = x[2:] + u * s
            counts[run] += int(np.count_nonzero(avoid.contains(np.hstack([p, v])[:-1])))
            x = np.concatenate([p[-1], v[-1]])
    return counts


def _runs(plant, grid, avoid, target, controller, x0):
    values = controller.lookup(x0)[2]
    samples = MonteCarloSamples(x0, np.zeros(len(x0)), (values + 1.0) * TAU, np.arange(len(x0)))
    judge = AbcdJudge.for_controller(controller, CellRegion(grid, np.ones(grid.num_cells, bool)),
                                     CellRegion(grid, target), CellRegion(grid, avoid))
    return run_monte_carlo(AbcdClosedLoopFactory(plant, controller), judge, samples,
                           MonteCarloOptions(workers=1, max_step_size=TAU / STEPS))


def test_a_sampled_robot_that_crosses_an_obstacle_between_samples_is_no_success(robot):
    plant, grid, avoid, target, controllers = robot
    sampled = controllers[False]
    assert sampled.guarantee == "sampled" and "t = k tau" in sampled.guarantee_text
    left = sampled.cells[(sampled.value > 0) & (grid.centers(sampled.cells)[:, 0] < 0.9)]
    assert left.size > 0  # the sampled controller jumps the wall
    x0 = grid.centers(left)
    result = _runs(plant, grid, avoid, target, sampled, x0)
    crossed = result.metric("steps_in_avoid") > 0
    fine = _fine_crossings(sampled, x0, target, CellRegion(grid, avoid))
    assert crossed.any() and result.num_errors == 0
    # The judge saw only real crossings; it may miss one only if it is shorter than its
    # logged step (tau / STEPS, reported as largest_gap_s).
    assert np.all(fine[crossed] > 0)
    assert np.all(fine[~crossed] <= FINE_POINTS // STEPS)
    assert np.all(result.metric("largest_gap_s") <= TAU / STEPS + 1e-12)
    # The promise at the samples held in every run ...
    assert np.all(result.metric("sampled_guarantee_met") == 1.0)
    assert np.all(result.metric("guarantee_met") == 1.0)
    # ... but a run through an obstacle is never a plain success.
    np.testing.assert_array_equal(result.success, ~crossed)


def test_an_inter_sample_robot_never_crosses_and_says_so(robot):
    plant, grid, avoid, target, controllers = robot
    inter = controllers[True]
    assert inter.guarantee == "continuous"
    x0 = grid.centers(inter.cells[inter.value > 0][::7])
    result = _runs(plant, grid, avoid, target, inter, x0)
    assert result.success_rate == 1.0
    assert np.all(result.metric("guarantee_met") == 1.0)
    assert not np.any(_fine_crossings(inter, x0, target, CellRegion(grid, avoid)))
