"""Growth bound (eq. 4.1.15): our expm vs Drake, the disturbance integral, paper eq. 4.3.2-3."""

import numpy as np
import pytest
from pydrake.systems.analysis import DiscreteTimeApproximation
from pydrake.systems.primitives import LinearSystem

from systems.abcd.growth_bound import GrowthBound, expm, growth_bound_operator
from systems.box import Box
from systems.errors import ParameterError
from systems.plants import Pendulum

EXPM_TOLERANCE = 1e-12
"""Relative agreement of two double-precision matrix exponentials."""

PAPER_DIGITS = 6e-4
"""The paper prints 4 significant digits."""


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_expm_matches_drakes_discretization(seed):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(4, 4)) * (3.0 if seed == 2 else 1.0)
    tau = 0.7
    drake = DiscreteTimeApproximation(LinearSystem(A, np.zeros((4, 1)), np.eye(4),
                                                   np.zeros((4, 1))), tau).A()
    np.testing.assert_allclose(expm(A * tau), drake, rtol=EXPM_TOLERANCE * 100, atol=1e-12)


def test_expm_of_nilpotent_and_zero():
    N = np.array([[0.0, 2.0], [0.0, 0.0]])
    np.testing.assert_allclose(expm(N), [[1.0, 2.0], [0.0, 1.0]], atol=1e-15)
    np.testing.assert_allclose(expm(np.zeros((3, 3))), np.eye(3))


def test_disturbance_integral_matches_quadrature():
    L = np.array([[0.0, 1.0], [19.6, -0.4]])
    w = np.array([0.01, 0.02])
    tau = 0.01
    E, drift = growth_bound_operator(L, tau, w)
    s = np.linspace(0.0, tau, 2001)
    values = np.array([expm(L * si) @ w for si in s])
    quadrature = np.trapezoid(values, s, axis=0)
    np.testing.assert_allclose(drift, quadrature, rtol=1e-6)
    np.testing.assert_allclose(E, expm(L * tau))


def test_pendulum_growth_bound_is_the_papers():
    plant = Pendulum()
    L = plant.growth_bound_matrix(np.array([0.0]), plant_box())
    E, _ = growth_bound_operator(L, 0.01, np.zeros(2))
    np.testing.assert_allclose(E, [[1.001, 0.01], [0.1957, 0.9970]], atol=PAPER_DIGITS)
    _, column = growth_bound_operator(L, 0.01, np.array([1.0, 0.0]))
    np.testing.assert_allclose(column, [0.01, 0.001], atol=PAPER_DIGITS)


def plant_box():
    return Box([-2.0, -3.0], [4.0, 1.0])


def test_radii_per_input_and_user_radius_post():
    bound = GrowthBound(matrix=lambda u, box: np.array([[0.0, abs(u[0])], [0.0, 0.0]]),
                        disturbance_bound=np.array([0.0, 0.1]))
    r = bound.radii(np.array([0.5, 0.5]), np.array([[0.0], [2.0]]), 1.0)
    np.testing.assert_allclose(r[0], [0.5, 0.6])
    np.testing.assert_allclose(r[1], [0.5 + 2 * 0.5 + 2 * 0.05, 0.6])
    user = GrowthBound(radius_post=lambda r, u: r * 2)
    np.testing.assert_allclose(user.radii(np.ones(2), np.zeros((3, 1)), 0.1), 2 * np.ones((3, 2)))
    with pytest.raises(ParameterError, match="exactly one"):
        GrowthBound()
    with pytest.raises(ParameterError, match=">= 0"):
        GrowthBound(matrix=lambda u, b: np.zeros((1, 1)), disturbance_bound=np.array([-1.0]))


@pytest.mark.parametrize("bound, match", [
    ([np.nan, 0.0], "must not contain NaN"), ([np.inf, 0.0], "must not contain NaN or inf"),
    ([-0.1, 0.0], ">= 0"), ("small", "real numbers"),
])
def test_disturbance_bounds_are_validated(bound, match):
    with pytest.raises(ParameterError, match=match):
        GrowthBound(matrix=lambda u, box: np.zeros((2, 2)), disturbance_bound=bound)


def test_radii_refuse_bad_tau_and_non_finite_matrices():
    bound = GrowthBound(matrix=lambda u, box: np.array([[np.nan, 0.0], [0.0, 0.0]]))
    with pytest.raises(ParameterError, match="non-finite entries"):
        bound.radii(np.ones(2), np.zeros((1, 1)), 0.1)
    good = GrowthBound(matrix=lambda u, box: np.zeros((2, 2)))
    with pytest.raises(ParameterError, match="tau must be a finite"):
        good.radii(np.ones(2), np.zeros((1, 1)), float("inf"))
    with pytest.raises(ParameterError, match="inputs must not contain"):
        good.radii(np.ones(2), np.array([[np.nan]]), 0.1)
