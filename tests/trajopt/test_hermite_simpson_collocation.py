"""Hermite-Simpson DirectCollocation: the paper's pendulum problems and the double integrator."""

import numpy as np
import pytest

from systems.trajopt import CollocationOptions, SolverOptions, solve_trajectory
from systems.trajopt.catalog import pendulum_moving_start, pendulum_swing_up
from systems.trajopt.hermite_simpson_defects import hermite_simpson_defects

REPLAY_BOUND_FIXED_TIME = 1e-2
"""Open-loop replay error of an N = 20 Hermite-Simpson reference at the paper's t_f
(measured 1.1e-3 and 2.5e-3); these plants are unstable, so errors grow along the replay."""

REPLAY_BOUND_FREE_TIME = 2e-1
"""Free t_f (measured 1.6e-2 and 9.5e-2): longer horizons amplify the discretization error."""


@pytest.mark.parametrize("make", [pendulum_swing_up, pendulum_moving_start])
def test_reaches_the_goal_at_the_paper_final_time(make, assert_reaches_goal):
    problem = make(fixed_time=True)
    reference = solve_trajectory(problem, CollocationOptions())
    assert_reaches_goal(reference, problem, REPLAY_BOUND_FIXED_TIME)
    assert reference.t_f == pytest.approx(problem.final_time)
    assert reference.input_interpolation == "foh" and reference.method == "collocation"


@pytest.mark.parametrize("make", [pendulum_swing_up, pendulum_moving_start])
def test_reaches_the_goal_with_free_final_time(make, assert_reaches_goal):
    problem = make()
    reference = solve_trajectory(problem)
    assert_reaches_goal(reference, problem, REPLAY_BOUND_FREE_TIME)
    lo, hi = problem.final_time_bounds
    assert lo <= reference.t_f <= hi


def test_double_integrator_matches_the_closed_form(rest_to_rest, assert_matches_double_integrator):
    reference = solve_trajectory(rest_to_rest(10), CollocationOptions())
    assert_matches_double_integrator(reference, 10, held_input=False)


def test_ipopt_finds_the_same_solution():
    problem = pendulum_swing_up(fixed_time=True)
    snopt = solve_trajectory(problem)
    ipopt = solve_trajectory(problem, CollocationOptions(solver=SolverOptions(solver="ipopt")))
    assert ipopt.solver == "ipopt" and "IPOPT" in ipopt.status
    assert ipopt.cost == pytest.approx(snopt.cost, rel=1e-5)
    assert ipopt.iterations > 0


def test_defects_vanish_at_the_solution_and_not_elsewhere():
    problem = pendulum_swing_up(fixed_time=True)
    r = solve_trajectory(problem)
    knots = r.times, r.states, r.inputs
    assert np.max(np.abs(hermite_simpson_defects(problem, *knots))) < 1e-6
    perturbed = r.states.copy()
    perturbed[0, 5] += 0.1
    assert np.max(np.abs(hermite_simpson_defects(problem, r.times, perturbed, r.inputs))) > 0.1


AGREEMENT = 1e-7
"""Our transcription and Drake's DirectCollocation solve the same NLP from the same guess."""


@pytest.mark.parametrize("fixed", [True, False], ids=["fixed_t_f", "free_t_f"])
def test_generated_and_drake_directcollocation_reach_the_same_optimum(fixed):
    problem = pendulum_swing_up(num_segments=20, fixed_time=fixed)
    ours = solve_trajectory(problem, CollocationOptions())
    drake = solve_trajectory(problem, CollocationOptions(derivatives="drake"))
    assert ours.cost == pytest.approx(drake.cost, rel=AGREEMENT)
    np.testing.assert_allclose(ours.states, drake.states, atol=1e-5)
    np.testing.assert_allclose(ours.inputs, drake.inputs, atol=1e-4)
    assert ours.evaluations > 0 and ours.evaluation_s > 0 and drake.evaluations == 0


def test_each_local_optimum_of_one_is_a_local_optimum_of_the_other():
    """At N = 12 with free t_f the two land in different optima (8.748 at t_f 2.42, 8.826 at
    3.42) from the straight line; each, warm-started from the other's, stays there."""
    problem = pendulum_swing_up(num_segments=12)
    ours = solve_trajectory(problem, CollocationOptions())
    drake = solve_trajectory(problem, CollocationOptions(derivatives="drake"))
    assert solve_trajectory(problem, CollocationOptions(), drake).cost == pytest.approx(
        drake.cost, rel=AGREEMENT)
    assert solve_trajectory(problem, CollocationOptions(derivatives="drake"), ours
                            ).cost == pytest.approx(ours.cost, rel=AGREEMENT)


def test_midpoint_input_form_has_its_quadratic_input_and_costs_no_more():
    problem = pendulum_swing_up(num_segments=20, fixed_time=True)
    linear = solve_trajectory(problem, CollocationOptions())
    midpoint = solve_trajectory(problem, CollocationOptions(midpoint_input=True))
    assert midpoint.method == "collocation_midpoint"
    assert midpoint.input_interpolation == "quadratic" and midpoint.times.size == 41
    assert midpoint.cost <= linear.cost + 1e-9  # more freedom, same basin
    mids = midpoint.inputs[:, 1::2]
    defects = hermite_simpson_defects(problem, midpoint.times[0::2], midpoint.states[:, 0::2],
                                      midpoint.inputs[:, 0::2], mids)
    assert np.max(np.abs(defects)) < 1e-6
    assert midpoint.replay_final_error < REPLAY_BOUND_FIXED_TIME
