"""Stage 2 (finite-horizon LQR along the reference), checked against stage 1 and eq. 3.2.27."""

import numpy as np
import pytest

from systems.errors import DimensionError, MatrixConditionError
from systems.lqr.stage1 import design_stage1
from systems.lqr.stage2 import design_stage2
from systems.plants import Nonlinear3D
from systems.trajopt.reference import Reference

PAPER_Q_PENDULUM = np.diag([10.0, 1.0])  # eq. (3.4.1)
PAPER_R = np.array([[20.0]])  # eq. (3.4.1), (3.4.3)
LONG_HORIZON_AGREEMENT = 1e-5  # relative |S(0) - S_stage1| after 30 s from Qf = 0
TERMINAL_EXACT = 1e-12  # S(t_f) is set to Qf, not integrated
RICCATI_RESIDUAL = 1e-3  # relative residual of eq. (3.2.27) on Drake's cubic dense output
GAIN_AGREEMENT = 1e-9  # K(t) vs R^-1 B(t)^T S(t) from our own Jacobians


def _constant_reference(x, u, duration: float, knots: int = 11) -> Reference:
    t = np.linspace(0.0, duration, knots)
    states = np.tile(np.asarray(x, dtype=float)[:, None], (1, knots))
    inputs = np.tile(np.asarray(u, dtype=float)[:, None], (1, knots))
    return Reference(t, states, np.zeros_like(states), inputs, goal=np.asarray(x, dtype=float))


def test_long_horizon_s0_equals_stage1_s(double_integrator):
    plant = double_integrator
    stage1 = design_stage1(plant, [0.0, 0.0], [0.0], np.eye(2), 1.0)
    reference = _constant_reference([0.0, 0.0], [0.0], duration=30.0)
    stage2 = design_stage2(plant, reference, np.eye(2), 1.0, Qf=np.zeros((2, 2)))
    S0 = stage2.S.value(0.0)
    assert np.max(np.abs(S0 - stage1.S)) / np.max(np.abs(stage1.S)) < LONG_HORIZON_AGREEMENT


def test_long_horizon_s0_equals_stage1_s_for_the_pendulum(pendulum):
    stage1 = design_stage1(pendulum, [np.pi, 0.0], [0.0], PAPER_Q_PENDULUM, PAPER_R)
    reference = _constant_reference([np.pi, 0.0], [0.0], duration=30.0)
    stage2 = design_stage2(pendulum, reference, PAPER_Q_PENDULUM, PAPER_R, Qf=np.eye(2))
    S0 = stage2.S.value(0.0)
    assert np.max(np.abs(S0 - stage1.S)) / np.max(np.abs(stage1.S)) < LONG_HORIZON_AGREEMENT


def test_terminal_condition_and_riccati_ode_along_the_swing_up(pendulum, swing_up):
    stage1 = design_stage1(pendulum, [np.pi, 0.0], [0.0], PAPER_Q_PENDULUM, PAPER_R)
    stage2 = design_stage2(pendulum, swing_up, PAPER_Q_PENDULUM, PAPER_R, Qf=stage1.S)
    np.testing.assert_allclose(stage2.S.value(swing_up.t_f), stage1.S, atol=TERMINAL_EXACT)
    S_dot = stage2.S.derivative(1)
    R_inv = np.linalg.inv(PAPER_R)
    for t in np.linspace(swing_up.t0, swing_up.t_f, 13)[1:-1]:
        A, B = pendulum.jacobians(swing_up.x(t), swing_up.u(t))
        S = stage2.S.value(t)
        residual = S_dot.value(t) + S @ A + A.T @ S - S @ B @ R_inv @ B.T @ S + PAPER_Q_PENDULUM
        assert np.max(np.abs(residual)) < RICCATI_RESIDUAL * np.max(np.abs(S))
        np.testing.assert_allclose(stage2.K.value(t), R_inv @ B.T @ S, atol=GAIN_AGREEMENT)


def test_reference_of_another_plant_is_rejected(swing_up):
    with pytest.raises(DimensionError, match="reference has n = 2"):
        design_stage2(Nonlinear3D(), swing_up, np.eye(3), 1.0, Qf=np.eye(3))


def test_square_root_method_needs_positive_definite_qf(pendulum, swing_up):
    with pytest.raises(MatrixConditionError, match="Qf must be positive definite"):
        design_stage2(pendulum, swing_up, PAPER_Q_PENDULUM, PAPER_R, Qf=np.zeros((2, 2)),
                      use_square_root_method=True)


def test_square_root_method_agrees_with_the_plain_riccati_ode(pendulum, swing_up):
    stage1 = design_stage1(pendulum, [np.pi, 0.0], [0.0], PAPER_Q_PENDULUM, PAPER_R)
    plain = design_stage2(pendulum, swing_up, PAPER_Q_PENDULUM, PAPER_R, Qf=stage1.S)
    root = design_stage2(pendulum, swing_up, PAPER_Q_PENDULUM, PAPER_R, Qf=stage1.S,
                         use_square_root_method=True)
    S_plain, S_root = plain.S.value(0.0), root.S.value(0.0)
    assert np.max(np.abs(S_plain - S_root)) < RICCATI_RESIDUAL * np.max(np.abs(S_plain))
