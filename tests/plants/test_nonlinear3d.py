"""Three-state system (eq. 2.3.2): dynamics, linearization and the paper's stage-1 S."""

import numpy as np
import pytest
from pydrake.systems.controllers import LinearQuadraticRegulator

from systems.errors import NotAnEquilibriumError
from systems.plants import Nonlinear3D

EXACT = 1e-12
PAPER_DIGITS = 5e-5


def test_dynamics_at_hand_computed_points():
    p = Nonlinear3D()
    np.testing.assert_allclose(p.f([0, 0, 0], [0]), [0, 0, 0], atol=EXACT)
    x, u = np.array([np.pi / 2, 0.0, np.pi / 2]), np.array([np.pi])
    expected = [-np.cos(np.pi) + 1 + 1, np.sin(np.pi) + 1, 1 + np.pi - 1]
    np.testing.assert_allclose(p.f(x, u), expected, atol=EXACT)


def test_linearization_at_origin_matches_hand_derivation():
    A, B = Nonlinear3D().linearize([0, 0, 0], [0])
    # D f1 = [0, 0, cos x3 | sin u], D f2 = [cos x1, 0, 0 | cos u], D f3 = [0, e^x2, 0 | 1]
    np.testing.assert_allclose(A, [[0, 0, 1], [1, 0, 0], [0, 1, 0]], atol=EXACT)
    np.testing.assert_allclose(B, [[0], [1], [1]], atol=EXACT)


def test_stage1_lqr_reproduces_paper_eq_3_4_4():
    A, B = Nonlinear3D().linearize([0, 0, 0], [0])
    _, S = LinearQuadraticRegulator(A, B, np.diag([10.0, 1.0, 1.0]), np.array([[20.0]]))
    paper = [[20.3206, 10.1431, 14.4684], [10.1431, 10.4979, 9.7904], [14.4684, 9.7904, 14.6787]]
    np.testing.assert_allclose(S, paper, atol=PAPER_DIGITS)


def test_start_state_is_not_an_equilibrium():
    with pytest.raises(NotAnEquilibriumError):
        Nonlinear3D().linearize([-np.pi] * 3, [0.0])
