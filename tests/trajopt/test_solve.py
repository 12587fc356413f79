"""solve_trajectory: dispatch, infeasible problems, warm starts, agreement between methods."""

import dataclasses

import numpy as np
import pytest

from systems.box import Box
from systems.errors import ParameterTypeError, SolverFailedError
from systems.plants import Pendulum
from systems.trajopt import (
    METHOD_NAMES,
    CollocationOptions,
    MultipleShootingOptions,
    OrthogonalCollocationOptions,
    SingleShootingOptions,
    SolverOptions,
    TrajectoryProblem,
    circular_obstacle,
    guess_from_samples,
    solve_trajectory,
)
from systems.trajopt.catalog import pendulum_swing_up
from tests.trajopt.conftest import CLOSED_FORM_SOLVER

ALL_METHODS = [CollocationOptions(), OrthogonalCollocationOptions(), MultipleShootingOptions(),
               SingleShootingOptions()]

EVERY_VARIANT = {
    "collocation": (CollocationOptions(solver=CLOSED_FORM_SOLVER), False),
    "collocation_drake": (CollocationOptions(solver=CLOSED_FORM_SOLVER, derivatives="drake"),
                          False),
    "collocation_midpoint": (CollocationOptions(solver=CLOSED_FORM_SOLVER, midpoint_input=True),
                             False),
    "legendre_D3": (OrthogonalCollocationOptions(solver=CLOSED_FORM_SOLVER), True),
    "legendre_D3_symbolic": (OrthogonalCollocationOptions(solver=CLOSED_FORM_SOLVER,
                                                          derivatives="symbolic"), True),
    "radau_D3": (OrthogonalCollocationOptions(points="radau", solver=CLOSED_FORM_SOLVER), True),
    "multiple_shooting": (MultipleShootingOptions(solver=CLOSED_FORM_SOLVER), True),
    "multiple_shooting_autodiff": (MultipleShootingOptions(solver=CLOSED_FORM_SOLVER,
                                                           derivatives="autodiff"), True),
    "single_shooting": (SingleShootingOptions(solver=CLOSED_FORM_SOLVER), True),
}
"""Every method and derivative source, with whether its input is held (the closed form then
is the discrete one of ``held_input_factor``)."""


@pytest.mark.parametrize("label", EVERY_VARIANT)
def test_double_integrator_closed_form_holds_for_every_method(
        label, rest_to_rest, assert_matches_double_integrator):
    options, held = EVERY_VARIANT[label]
    reference = solve_trajectory(rest_to_rest(10), options)
    assert_matches_double_integrator(reference, 10, held_input=held)
    assert reference.quality == "solved"
    assert reference.method == {"collocation_midpoint": "collocation_midpoint"}.get(
        label, reference.method)

AGREEMENT_COEFFICIENT = 40.0
"""Methods agree on the fixed-t_f swing-up cost within AGREEMENT_COEFFICIENT / N^2 (relative):
first-order hold (collocation) against held inputs differ by O(1/N^2) (measured 1.0% at N = 20)."""


def _weak_swing_up(num_segments=10):
    return TrajectoryProblem(plant=Pendulum(input_limit=0.01), num_segments=num_segments,
                             initial_state=[0.0, 0.0], goal_state=[np.pi, 0.0], final_time=1.0,
                             name="weak_swing_up")


@pytest.mark.parametrize("options", ALL_METHODS, ids=lambda o: type(o).__name__)
def test_infeasible_problem_raises_with_status_and_violations(options):
    with pytest.raises(SolverFailedError) as info:
        solve_trajectory(_weak_swing_up(), options)
    error = info.value
    assert error.status and "Infeasible" in error.status
    assert len(error.violated) > 0
    assert "did not find a solution" in str(error)


def test_unknown_options_type_raises():
    with pytest.raises(ParameterTypeError, match="CollocationOptions"):
        solve_trajectory(pendulum_swing_up(), SolverOptions())
    with pytest.raises(ParameterTypeError, match="guess must be a Reference"):
        solve_trajectory(pendulum_swing_up(), CollocationOptions(), guess=np.zeros((2, 3)))
    with pytest.raises(ParameterTypeError, match="problem must be a TrajectoryProblem"):
        solve_trajectory("pendulum", CollocationOptions())


def test_method_names_are_those_of_method_names():
    """One name per method (issue 9, 6b: it was multiple_shooting_vectorized)."""
    problem = pendulum_swing_up(num_segments=6, fixed_time=True)
    names = {solve_trajectory(problem, options).method for options in ALL_METHODS}
    assert names == {"collocation", "orthogonal_legendre_D3", "multiple_shooting",
                     "single_shooting"}
    assert {n.split("_legendre")[0] for n in names} <= set(METHOD_NAMES)


@pytest.mark.parametrize("options", ALL_METHODS, ids=lambda o: type(o).__name__)
def test_warm_start_from_another_reference_converges_fast(options):
    problem = pendulum_swing_up(num_segments=10, fixed_time=True)
    cold = solve_trajectory(problem, MultipleShootingOptions())
    warm = solve_trajectory(problem, options, guess=cold)
    assert warm.iterations <= cold.iterations
    assert warm.cost == pytest.approx(cold.cost, rel=0.05)


@pytest.mark.slow
def test_costs_agree_and_the_tolerance_shrinks_with_n():
    spreads = {}
    for N in (10, 20, 40):
        problem = pendulum_swing_up(num_segments=N, fixed_time=True)
        costs = [solve_trajectory(problem, o).cost for o in ALL_METHODS[:3]]
        spreads[N] = (max(costs) - min(costs)) / min(costs)
        assert spreads[N] < AGREEMENT_COEFFICIENT / N**2, (N, costs)
    assert spreads[40] < spreads[20] < spreads[10]


def test_user_guess_from_samples():
    problem = pendulum_swing_up(num_segments=10, fixed_time=True)
    t = np.linspace(0, 1.9514, 5)
    guess = guess_from_samples(t, np.vstack([np.pi * t / t[-1], np.zeros(5)]), np.zeros((1, 5)))
    reference = solve_trajectory(problem, CollocationOptions(), guess=guess)
    np.testing.assert_allclose(reference.x_final, problem.goal_state, atol=1e-6)


@pytest.mark.parametrize("options", ALL_METHODS[:3], ids=lambda o: type(o).__name__)
def test_path_constraint_and_goal_box_are_respected(options):
    """Avoid a disc in the phase plane that the unconstrained swing-up crosses."""
    base = pendulum_swing_up(num_segments=20, fixed_time=True)
    free = solve_trajectory(base, options)
    inside = np.argmax(np.abs(free.states[1]))
    center = free.states[:, inside] + np.array([0.1, 0.0])  # off the path: grad h != 0 there
    radius = 0.3
    obstacle = circular_obstacle(center, radius)
    goal = Box.around([np.pi, 0.0], 0.05)
    problem = dataclasses.replace(base, path_constraints=(obstacle,), goal_state=None,
                                  goal_box=goal)
    reference = solve_trajectory(problem, options, guess=free)
    knots = reference.x(np.arange(21) * reference.t_f / 20)  # imposed at the segment knots
    assert np.min(np.linalg.norm(knots.T - center, axis=1)) >= radius - 1e-6
    assert np.min(np.linalg.norm(free.states.T - center, axis=1)) < radius
    assert goal.contains(reference.x_final, tolerance=1e-6)
    assert reference.goal.size == 2


@pytest.mark.parametrize("options", ALL_METHODS, ids=lambda o: type(o).__name__)
def test_initial_box_leaves_the_start_free(options):
    base = pendulum_swing_up(num_segments=10, fixed_time=True)
    start = Box.around([0.0, 0.0], 0.2)
    problem = dataclasses.replace(base, initial_state=None, initial_box=start)
    reference = solve_trajectory(problem, options)
    assert start.contains(reference.states[:, 0], tolerance=1e-8)
    fixed_start = solve_trajectory(base, options)
    assert reference.cost <= fixed_start.cost + 1e-6  # a larger feasible set costs no more
    assert reference.replay_final_error < 0.05


@pytest.mark.parametrize("options", [OrthogonalCollocationOptions(), MultipleShootingOptions()],
                         ids=lambda o: type(o).__name__)
def test_ipopt_on_mathematical_program_methods(options):
    problem = pendulum_swing_up(num_segments=10, fixed_time=True)
    snopt = solve_trajectory(problem, options)
    ipopt = solve_trajectory(problem, dataclasses.replace(options,
                                                          solver=SolverOptions(solver="ipopt")))
    assert ipopt.cost == pytest.approx(snopt.cost, rel=1e-5)
    assert ipopt.iterations > 0 and ipopt.solver == "ipopt"


FINAL_INPUT_EXACT = 1e-8


@pytest.mark.parametrize("options", ALL_METHODS, ids=lambda o: type(o).__name__)
def test_final_input_is_imposed_and_the_goal_still_reached(options):
    problem = dataclasses.replace(pendulum_swing_up(fixed_time=True), final_input=np.zeros(1))
    reference = solve_trajectory(problem, options)
    assert np.max(np.abs(reference.u(reference.t_f))) <= FINAL_INPUT_EXACT
    assert np.max(np.abs(reference.x_final - problem.goal_state)) <= 1e-6
    free = solve_trajectory(pendulum_swing_up(fixed_time=True), options)
    assert abs(free.u_final[0]) > 100 * FINAL_INPUT_EXACT  # the constraint was not idle
    assert reference.cost >= free.cost - 1e-6  # a constrained optimum costs no less
