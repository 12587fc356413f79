"""Nominal successor by vectorized RK4, and translation invariance read off the plant."""

import numpy as np

from systems.abcd.growth_bound import expm
from systems.abcd.successor import invariant_dimensions, rk4_flow, successor_displacements
from systems.plants import Pendulum, Unicycle
from systems.plants.scots_vehicle import ScotsVehicle

RK4_TOLERANCE = 1e-9
"""RK4 with 10 steps of 0.01 on a linear system with |A| ~ 5: error ~ (h|A|)^5 / 120."""


def test_rk4_matches_the_exact_linear_flow():
    A = np.array([[0.0, 1.0], [-4.0, -0.3]])
    B = np.array([0.0, 1.0])

    def f(X, U):
        return X @ A.T + U[:, :1] * B

    rng = np.random.default_rng(3)
    X = rng.normal(size=(50, 2))
    U = np.zeros((50, 1))
    out = rk4_flow(f, X, U, 0.1, 10)
    np.testing.assert_allclose(out, X @ expm(A * 0.1).T, atol=RK4_TOLERANCE)


def test_displacements_cover_points_times_inputs():
    def f(X, U):
        return np.broadcast_to(U, X.shape).copy()

    d = successor_displacements(f, np.zeros((4, 1)), np.array([[1.0], [-2.0]]), 0.5, 3,
                                chunk_points=3)
    assert d.shape == (4, 2, 1)
    np.testing.assert_allclose(d[:, 0, 0], 0.5)
    np.testing.assert_allclose(d[:, 1, 0], -1.0)


def test_invariant_dimensions():
    assert invariant_dimensions(Unicycle()) == (0, 1)
    assert invariant_dimensions(ScotsVehicle()) == (0, 1)
    assert invariant_dimensions(Pendulum()) == ()
