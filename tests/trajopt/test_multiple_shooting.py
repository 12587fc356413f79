"""Direct multiple shooting: exact derivatives, the pendulum problems, the double integrator."""

import numpy as np
import pytest

from systems.trajopt import MultipleShootingOptions, solve_trajectory
from systems.trajopt.catalog import pendulum_moving_start, pendulum_swing_up
from systems.trajopt.multiple_shooting import rk4_substates

REPLAY_BOUND = 1e-3
"""Replay error of RK4 (4 substeps) multiple shooting at N = 20 (measured 7e-5..2e-4)."""


@pytest.mark.parametrize("make", [pendulum_swing_up, pendulum_moving_start])
def test_reaches_the_goal(make, assert_reaches_goal):
    problem = make(fixed_time=True)
    reference = solve_trajectory(problem, MultipleShootingOptions())
    assert_reaches_goal(reference, problem, REPLAY_BOUND)
    assert reference.input_interpolation == "zoh"


def test_generated_and_autodiff_derivatives_give_the_same_solution():
    problem = pendulum_swing_up(num_segments=10, fixed_time=True)
    a = solve_trajectory(problem, MultipleShootingOptions(derivatives="generated"))
    b = solve_trajectory(problem, MultipleShootingOptions(derivatives="autodiff"))
    assert a.cost == pytest.approx(b.cost, rel=1e-9)
    np.testing.assert_allclose(a.inputs, b.inputs, atol=1e-6)


def test_rk4_is_fourth_order():
    problem = pendulum_swing_up()
    x0, u = np.array([0.3, 0.0]), np.array([1.0])
    fine = rk4_substates(problem, x0, u, 1.0, 512)[-1]
    errors = [np.linalg.norm(rk4_substates(problem, x0, u, 1.0, s)[-1] - fine) for s in (32, 64)]
    assert 14 < errors[0] / errors[1] < 19


@pytest.mark.parametrize("derivatives", ["generated", "autodiff"])
def test_double_integrator_matches_the_closed_form(
        rest_to_rest, derivatives, assert_matches_double_integrator):
    reference = solve_trajectory(rest_to_rest(10), MultipleShootingOptions(derivatives=derivatives))
    assert_matches_double_integrator(reference, 10, held_input=True)


def test_state_cost_rides_along_as_a_quadrature_state(rest_to_rest):
    """With Q > 0 both derivative modes integrate the same cost (checked against each other)."""
    import dataclasses

    problem = dataclasses.replace(rest_to_rest(8), state_weight=np.diag([1.0, 0.0]))
    a = solve_trajectory(problem, MultipleShootingOptions(derivatives="generated"))
    b = solve_trajectory(problem, MultipleShootingOptions(derivatives="autodiff"))
    assert a.cost == pytest.approx(b.cost, rel=1e-8)
    assert a.cost > 12.0
