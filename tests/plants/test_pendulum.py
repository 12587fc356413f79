"""Pendulum (eq. 2.3.1): dynamics at hand-computed points, linearization, paper's stage-1 S."""

import numpy as np
import pytest
from pydrake.systems.controllers import LinearQuadraticRegulator

from systems.box import Box
from systems.errors import NotAnEquilibriumError, ParameterError
from systems.plants import Pendulum, PendulumParameters, parameters_from_mapping

EXACT = 1e-12
PAPER_DIGITS = 5e-5  # the paper prints S to 4 decimals


def test_dynamics_at_hand_computed_points():
    p = Pendulum()
    # I = 0.25, mgl/I = 19.6, b/I = 0.4, 1/I = 4
    np.testing.assert_allclose(p.f([0, 0], [0]), [0, 0], atol=EXACT)
    np.testing.assert_allclose(p.f([np.pi / 2, 1.0], [2.0]), [1.0, -19.6 - 0.4 + 8.0], atol=EXACT)
    np.testing.assert_allclose(p.f([0.0, -2.0], [0.0], w=[0.1, -0.2]), [-1.9, 0.8 - 0.2],
                               atol=EXACT)


def test_parameters_change_the_dynamics():
    p = Pendulum(PendulumParameters(mass=2.0, length=1.0, damping=0.0, gravity=10.0))
    # I = 2, mgl/I = 10, 1/I = 0.5
    np.testing.assert_allclose(p.f([np.pi / 2, 3.0], [1.0]), [3.0, -10.0 + 0.5], atol=EXACT)


def test_linearization_upright_matches_hand_derivation():
    A, B = Pendulum().linearize([np.pi, 0.0], [0.0])
    np.testing.assert_allclose(A, [[0, 1], [19.6, -0.4]], atol=1e-12)
    np.testing.assert_allclose(B, [[0], [4.0]], atol=1e-12)


def test_stage1_lqr_reproduces_paper_eq_3_4_2():
    A, B = Pendulum().linearize([np.pi, 0.0], [0.0])
    _, S = LinearQuadraticRegulator(A, B, np.diag([10.0, 1.0]), np.array([[20.0]]))
    # Paper: S11 = 230.8806, S12 = 49.2538; its S22 = 230.8806 is a typo for 10.6640.
    np.testing.assert_allclose(S, [[230.8806, 49.2538], [49.2538, 10.6640]], atol=PAPER_DIGITS)


def test_linearizing_at_a_non_equilibrium_names_the_residual():
    with pytest.raises(NotAnEquilibriumError, match="not an equilibrium") as info:
        Pendulum().linearize([np.pi / 2, 0.0], [0.0])
    np.testing.assert_allclose(info.value.residual, [0.0, -19.6], atol=1e-12)


def test_unknown_and_invalid_parameters_raise():
    with pytest.raises(ParameterError, match=r"unknown parameter\(s\) \['mas'\]"):
        parameters_from_mapping(PendulumParameters, {"mas": 1.0})
    assert parameters_from_mapping(PendulumParameters, {"mass": 2.0}).mass == 2.0
    with pytest.raises(TypeError, match="mas"):
        PendulumParameters(mas=1.0)
    with pytest.raises(ParameterError, match="length"):
        PendulumParameters(length=0.0)
    with pytest.raises(ParameterError, match="input_limit"):
        Pendulum(input_limit=-1.0)


def test_paper_growth_bound_eq_4_3_1():
    p = Pendulum()
    L = p.growth_bound_matrix([0.0], Box([-2, -3], [4, 1]))
    np.testing.assert_allclose(L, [[0, 1], [19.6, -0.4]], atol=EXACT)
    # Over a box where |cos x1| <= cos(1), the bound is tighter.
    L_small = p.growth_bound_matrix([0.0], Box([1.0, -1], [2.0, 1]))
    assert L_small[1, 0] == pytest.approx(19.6 * np.cos(1.0))
