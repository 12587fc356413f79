"""Stage 1 (LQR at the goal) against closed-form and published values."""

import numpy as np
import pytest

from systems.errors import DimensionError, NotAnEquilibriumError, ParameterError, SolverFailedError
from systems.lqr.stage1 import design_stage1
from systems.plants import Nonlinear3D

PAPER_Q_PENDULUM = np.diag([10.0, 1.0])  # eq. (3.4.1)
PAPER_R = np.array([[20.0]])  # eq. (3.4.1), (3.4.3)
CLOSED_FORM = 1e-9  # Drake's ARE solver vs the analytic double-integrator solution
PAPER_DIGITS = 5e-5  # the paper prints 4 decimals

# Eq. (3.4.2) with its S22 typo (printed 230.8806) replaced by 10.6640, see DRAKE_NOTES.md.
PAPER_S_PENDULUM = np.array([[230.8806, 49.2538], [49.2538, 10.6640]])
PAPER_S_NONLINEAR3D = np.array([  # eq. (3.4.4)
    [20.3206, 10.1431, 14.4684],
    [10.1431, 10.4979, 9.7904],
    [14.4684, 9.7904, 14.6787],
])


def test_double_integrator_gain_is_one_and_sqrt_three(double_integrator):
    result = design_stage1(double_integrator, [0.0, 0.0], [0.0], np.eye(2), 1.0)
    np.testing.assert_allclose(result.K, [[1.0, np.sqrt(3.0)]], atol=CLOSED_FORM)
    s3 = np.sqrt(3.0)
    np.testing.assert_allclose(result.S, [[s3, 1.0], [1.0, s3]], atol=CLOSED_FORM)
    assert np.all(result.closed_loop_eigenvalues.real < 0)


def test_riccati_residual_is_zero(double_integrator):
    result = design_stage1(double_integrator, [0.0, 0.0], [0.0], np.diag([3.0, 0.5]), 2.0)
    A, B, S = result.A, result.B, result.S
    residual = S @ A + A.T @ S - S @ B @ np.linalg.solve(result.R, B.T) @ S + result.Q
    assert np.max(np.abs(residual)) < CLOSED_FORM


def test_pendulum_matches_paper_eq_3_4_2(pendulum):
    result = design_stage1(pendulum, [np.pi, 0.0], [0.0], PAPER_Q_PENDULUM, PAPER_R)
    np.testing.assert_allclose(result.S, PAPER_S_PENDULUM, atol=PAPER_DIGITS)
    np.testing.assert_allclose(result.control([np.pi, 0.0]), [0.0])


def test_nonlinear3d_matches_paper_eq_3_4_4():
    result = design_stage1(Nonlinear3D(), np.zeros(3), [0.0], np.diag([10.0, 1.0, 1.0]), PAPER_R)
    np.testing.assert_allclose(result.S, PAPER_S_NONLINEAR3D, atol=PAPER_DIGITS)


def test_goal_that_is_not_an_equilibrium_raises(pendulum):
    with pytest.raises(NotAnEquilibriumError, match="not an equilibrium"):
        design_stage1(pendulum, [np.pi / 2, 0.0], [0.0], PAPER_Q_PENDULUM, PAPER_R)


def test_zero_q_at_a_stable_equilibrium_gives_singular_s_and_raises(pendulum):
    # At the bottom the damped pendulum is stable: with Q = 0, S = 0 is the stabilizing
    # solution, so Corollary 3.2.1.1 does not apply.
    with pytest.raises(SolverFailedError, match="not positive definite"):
        design_stage1(pendulum, [0.0, 0.0], [0.0], np.zeros((2, 2)), PAPER_R)


def test_unstabilizable_goal_raises(double_integrator):
    # Q = 0 on the double integrator: no stabilizing ARE solution exists.
    with pytest.raises(SolverFailedError):
        design_stage1(double_integrator, [0.0, 0.0], [0.0], np.zeros((2, 2)), 1.0)


def test_a_nan_tolerance_cannot_pass_a_non_equilibrium(pendulum):
    # |f| > NaN is False: without the check any goal would pass as an equilibrium
    with pytest.raises(ParameterError, match="equilibrium_tolerance must be a finite"):
        design_stage1(pendulum, [np.pi / 2, 0.0], [0.0], PAPER_Q_PENDULUM, PAPER_R,
                      equilibrium_tolerance=np.nan)


def test_a_non_finite_or_misshaped_goal_is_refused(pendulum):
    with pytest.raises(ParameterError, match="design_stage1 x_f must not contain NaN"):
        design_stage1(pendulum, [np.nan, 0.0], [0.0], PAPER_Q_PENDULUM, PAPER_R)
    with pytest.raises(DimensionError, match=r"design_stage1 u_f must have shape \(1,\)"):
        design_stage1(pendulum, [np.pi, 0.0], [0.0, 0.0], PAPER_Q_PENDULUM, PAPER_R)
