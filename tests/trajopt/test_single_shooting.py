"""Direct single shooting: the pendulum problems and the double integrator."""

import pytest

from studies.problems import pendulum_moving_start, pendulum_swing_up
from systems.trajopt import MultipleShootingOptions, SingleShootingOptions, solve_trajectory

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
