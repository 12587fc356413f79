"""Orthogonal (Legendre-Gauss / Radau) collocation: the points, the quadrature, the solutions."""

import numpy as np
import pytest

from systems.trajopt import OrthogonalCollocationOptions, solve_trajectory
from systems.trajopt.catalog import pendulum_moving_start, pendulum_swing_up
from systems.trajopt.orthogonal import collocation_points, collocation_scheme
from tests.trajopt.conftest import CLOSED_FORM_SOLVER

REPLAY_BOUND = {"legendre": 1e-4, "radau": 2e-2}
"""Replay error at N = 20, D = 3 (measured 3e-6..1e-6 Legendre, 9e-4..4e-3 Radau)."""

DEVIATION_BOUND = 1e-2
"""max_t |x - x_ref|: dominated by the cubic Hermite x_ref between the nodes (measured 1.4e-3)."""


@pytest.mark.parametrize("degree", range(1, 6))
@pytest.mark.parametrize("points", ["legendre", "radau"])
def test_quadrature_is_exact_to_its_order(points, degree):
    s = collocation_scheme(points, degree)
    exact_degree = 2 * degree - 1 if points == "legendre" else 2 * degree - 2
    for p in range(exact_degree + 1):
        assert s.weights @ s.tau[1:] ** p == pytest.approx(1.0 / (p + 1), abs=1e-12)
    # the differentiation matrix is exact on polynomials of degree <= D
    for p in range(degree + 1):
        np.testing.assert_allclose(s.differentiation @ s.tau**p, p * s.tau[1:] ** max(p - 1, 0)
                                   if p else 0.0, atol=1e-10)
    assert s.continuity @ np.ones(degree + 1) == pytest.approx(1.0)


def test_known_points():
    np.testing.assert_allclose(collocation_points("legendre", 1), [0.5])
    np.testing.assert_allclose(collocation_points("radau", 1), [1.0])
    np.testing.assert_allclose(collocation_points("radau", 2), [1.0 / 3.0, 1.0])
    g = 0.5 * np.sqrt(3.0 / 5.0)
    np.testing.assert_allclose(collocation_points("legendre", 3), [0.5 - g, 0.5, 0.5 + g])


@pytest.mark.parametrize("points", ["legendre", "radau"])
@pytest.mark.parametrize("make", [pendulum_swing_up, pendulum_moving_start])
def test_reaches_the_goal(make, points, assert_reaches_goal):
    problem = make(fixed_time=True)
    reference = solve_trajectory(problem, OrthogonalCollocationOptions(degree=3, points=points))
    assert_reaches_goal(reference, problem, REPLAY_BOUND[points], DEVIATION_BOUND)
    assert reference.input_interpolation == "zoh"


@pytest.mark.parametrize("degree", [1, 3, 5])
@pytest.mark.parametrize("points", ["legendre", "radau"])
def test_double_integrator_matches_the_closed_form(
        rest_to_rest, points, degree, assert_matches_double_integrator):
    reference = solve_trajectory(rest_to_rest(10), OrthogonalCollocationOptions(
        degree=degree, points=points, solver=CLOSED_FORM_SOLVER))
    assert_matches_double_integrator(reference, 10, held_input=True)


def test_replay_error_falls_with_the_degree():
    problem = pendulum_swing_up(fixed_time=True)
    errors = [solve_trajectory(problem, OrthogonalCollocationOptions(degree=d)).replay_final_error
              for d in (1, 3, 5)]
    assert errors[0] > 100 * errors[1]
    assert errors[1] > 10 * errors[2]


@pytest.mark.parametrize("points", ["legendre", "radau"])
def test_symbolic_and_generated_defects_give_the_same_solution(points):
    problem = pendulum_swing_up(num_segments=10, fixed_time=True)
    a = solve_trajectory(problem, OrthogonalCollocationOptions(points=points,
                                                               derivatives="symbolic"))
    b = solve_trajectory(problem, OrthogonalCollocationOptions(points=points,
                                                               derivatives="generated"))
    assert a.cost == pytest.approx(b.cost, rel=1e-9)
    np.testing.assert_allclose(a.states, b.states, atol=1e-7)
