"""Direct single shooting: the pendulum problems and the double integrator."""

import dataclasses

import numpy as np
import pytest

from systems.box import Box
from systems.trajopt import (
    CollocationOptions,
    MultipleShootingOptions,
    SingleShootingOptions,
    single_shooting,
    solve_trajectory,
)
from systems.trajopt.catalog import pendulum_moving_start, pendulum_swing_up
from systems.trajopt.dynamics import dynamics_derivatives
from systems.trajopt.problem import circular_obstacle

REPLAY_BOUND = 1e-3
"""Same RK4 model as multiple shooting (measured 7e-5 and 1.6e-4)."""


@pytest.mark.parametrize("make", [pendulum_swing_up, pendulum_moving_start])
def test_reaches_the_goal(make, assert_reaches_goal):
    problem = make(fixed_time=True)
    reference = solve_trajectory(problem, SingleShootingOptions())
    assert_reaches_goal(reference, problem, REPLAY_BOUND)
    assert reference.max_defect == 0.0


def test_same_optimum_as_multiple_shooting():
    problem = pendulum_swing_up(num_segments=10, fixed_time=True)
    single = solve_trajectory(problem, SingleShootingOptions())
    multiple = solve_trajectory(problem, MultipleShootingOptions())
    assert single.cost == pytest.approx(multiple.cost, rel=1e-6)


def test_double_integrator_matches_the_closed_form(rest_to_rest, assert_matches_double_integrator):
    reference = solve_trajectory(rest_to_rest(10), SingleShootingOptions())
    assert_matches_double_integrator(reference, 10, held_input=True)


@pytest.mark.parametrize("free_start", [False, True])
@pytest.mark.parametrize("fixed_time", [True, False])
def test_compiled_knots_are_the_jets_knots(fixed_time, free_start):
    """The chain rule over compiled segment flows against forward jets through every RK4
    step, with a path constraint, a free t_f and a start free in a box."""
    problem = pendulum_swing_up(num_segments=6, fixed_time=fixed_time)
    changes = {"path_constraints": (circular_obstacle([1.0, 1.0], 0.3),)}
    if free_start:
        changes.update(initial_state=None, initial_box=Box([-0.1, -0.2], [0.1, 0.2]))
    problem = dataclasses.replace(problem, **changes)
    layout = single_shooting._Layout(problem)
    compiled = dynamics_derivatives(problem.plant).compiled
    assert compiled is not None
    fast = single_shooting._compiled_knot_function(problem, layout, 4, compiled)
    slow = single_shooting._jets_knot_function(problem, layout, 4)
    z = np.random.default_rng(4).normal(size=layout.size) * 0.5
    if not fixed_time:
        z[layout.N * layout.m] = 2.0
    for a, b in zip(fast(z), slow(z), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)



@pytest.mark.slow
def test_warm_started_free_time_solve_is_robust_to_rounding():
    """Chapter 2's agreement check: from the collocation optimum, single shooting with a free
    t_f reaches multiple shooting's cost; perturbations at rounding level and above used to
    stall SNOPT's full-memory Hessian at its iteration limit."""
    problem = pendulum_swing_up()
    seed = solve_trajectory(problem, CollocationOptions())
    target = solve_trajectory(problem, MultipleShootingOptions(), seed).cost
    rng = np.random.default_rng(7)
    for scale in (0.0, 1e-12, 1e-9, 1e-6):
        guess = dataclasses.replace(seed, inputs=seed.inputs
                                    + scale * rng.normal(size=seed.inputs.shape))
        reference = solve_trajectory(problem, SingleShootingOptions(), guess)
        assert reference.cost == pytest.approx(target, rel=1e-5)


def test_single_shooting_defaults_to_the_limited_memory_hessian():
    assert SingleShootingOptions().solver.hessian == "limited"
