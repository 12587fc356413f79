"""Stage-1 certificates against closed forms, against the sampled loop, and against Drake
simulations of the saturated closed loop."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import MatrixGain, Saturation

from systems.box import Box
from systems.certificates import CertificateOptions, certify_stage1_region
from systems.certificates.sampled_check import ellipsoid_points
from systems.errors import ParameterError
from systems.lqr import design_stage1
from systems.plants import Pendulum, Plant

SEARCH = 0.02  # the line search's relative tolerance (CertificateOptions default)


def double_integrator(limit: float) -> Plant:
    return Plant("double_integrator", lambda x, u: [x[1], u[0]], ("q", "v"), ("u",),
                 Box([-limit], [limit]))


def cubic(limit: float) -> Plant:
    """x' = x^3 + u: with Q = R = 1, K = S = 1 and V' = -2 x^2 (1 - x^2), so rho = 1 exactly."""
    return Plant("cubic", lambda x, u: [x[0] ** 3 + u[0]], ("x",), ("u",),
                 Box([-limit], [limit]))


def test_double_integrator_restricted_region_is_the_unsaturated_ellipse():
    plant = double_integrator(2.0)
    s1 = design_stage1(plant, [0.0, 0.0], [0.0], np.eye(2), np.eye(1))
    cert = certify_stage1_region(plant, s1.x_f, s1.u_f, s1.K, s1.S, [-2.0], [2.0],
                                 CertificateOptions(saturation="restrict"))
    k = s1.K[0]
    analytic = 2.0**2 / (k @ np.linalg.solve(s1.S, k))  # largest ellipse in |K x| <= 2
    assert cert.certified and cert.gram_margin > 0 and cert.sampled_margin < 0
    assert cert.rho == pytest.approx(analytic, rel=1e-12)


def _saturated_double_integrator_level(S, K, limit, rays=200_001) -> float:
    """inf { V(x) : V'(x) >= 0 } of q'' = sat(-K x) on rays x = r e, e' S e = 1 (V = r^2).

    Unsaturated (r |K e| <= limit) V' = -x'(Q + K'RK)x < 0; saturated, u = -limit sign(K e)
    and V' = 2 r (r e'SAe + e'SB u), which first vanishes at r = -e'SB u / e'SAe."""
    A, B = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([0.0, 1.0])
    phi = np.linspace(0.0, 2.0 * np.pi, rays)
    L = np.linalg.cholesky(S)
    E = np.linalg.solve(L.T, np.stack([np.cos(phi), np.sin(phi)])).T
    ke = E @ K
    r_sat = limit / np.abs(ke)
    a = np.einsum("ki,ij,kj->k", E, S @ A, E)
    b = (E @ S @ B) * (-limit * np.sign(ke))
    with np.errstate(divide="ignore", invalid="ignore"):
        crossing = np.where((a > 0) & (b < 0), np.maximum(-b / a, r_sat), np.inf)
    crossing = np.where((a > 0) & (b >= 0), r_sat, crossing)
    return float(np.min(crossing) ** 2)


def test_saturated_double_integrator_region_is_the_analytic_one():
    plant = double_integrator(1.0)
    s1 = design_stage1(plant, [0.0, 0.0], [0.0], np.eye(2), np.eye(1))
    cert = certify_stage1_region(plant, s1.x_f, s1.u_f, s1.K, s1.S, [-1.0], [1.0],
                                 CertificateOptions(saturation="piecewise"))
    exact = _saturated_double_integrator_level(s1.S, s1.K[0], 1.0)
    assert cert.certified and cert.rho > 2 * cert.rho_saturation  # past saturation
    assert exact * (1 - 2 * SEARCH) <= cert.rho <= exact


def test_cubic_plant_region_is_the_analytic_one():
    plant = cubic(10.0)
    s1 = design_stage1(plant, [0.0], [0.0], np.eye(1), np.eye(1))
    np.testing.assert_allclose([s1.K[0, 0], s1.S[0, 0]], [1.0, 1.0], atol=1e-9)
    cert = certify_stage1_region(plant, s1.x_f, s1.u_f, s1.K, s1.S, [-10.0], [10.0])
    assert cert.certified
    assert 1.0 - 2 * SEARCH <= cert.rho <= 1.0  # never above the analytic region
    assert cert.rho_upper == pytest.approx(1.0, rel=1e-6)


def test_unsaturated_linear_plant_is_certified_up_to_the_search_cap():
    plant = double_integrator(np.inf)
    s1 = design_stage1(plant, [0.0, 0.0], [0.0], np.eye(2), np.eye(1))
    cert = certify_stage1_region(plant, s1.x_f, s1.u_f, s1.K, s1.S, [-np.inf], [np.inf])
    assert cert.certified and np.isinf(cert.rho_upper) and cert.rho == pytest.approx(1e6)


def _stage1_loop(plant, s1, limit):
    builder = DiagramBuilder()
    drake_plant = builder.AddSystem(plant.drake_system())
    gain = builder.AddSystem(MatrixGain(-s1.K))
    saturation = builder.AddSystem(Saturation([-limit], [limit]))
    builder.Connect(drake_plant.get_output_port(0), gain.get_input_port(0))
    builder.Connect(gain.get_output_port(0), saturation.get_input_port(0))
    builder.Connect(saturation.get_output_port(0), drake_plant.get_input_port(0))
    return builder.Build()


@pytest.mark.slow
def test_pendulum_region_holds_in_saturated_drake_simulations():
    limit = 1.0  # tighter than the paper's 5: the certified set reaches into saturation
    plant = Pendulum(input_limit=limit)
    s1 = design_stage1(plant, [np.pi, 0.0], [0.0], np.diag([10.0, 1.0]), np.array([[20.0]]))
    cert = certify_stage1_region(plant, s1.x_f, s1.u_f, s1.K, s1.S, [-limit], [limit],
                                 CertificateOptions(saturation="piecewise"))
    assert cert.certified and cert.rho <= cert.rho_upper
    assert cert.rho > 2 * cert.rho_saturation  # the law saturates in much of the set
    # Shift the loop so that the goal is the origin of the gain: x - x_f enters MatrixGain.
    shifted = Plant("pendulum_error", lambda e, u: plant.vector_field(
        np.array([e[0] + np.pi, e[1]], dtype=object), u), ("e1", "e2"), ("u",),
        Box([-limit], [limit]))
    diagram = _stage1_loop(shifted, s1, limit)
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    rng = np.random.default_rng(7)
    starts = _inside(rng, cert, 1000)
    worst = 0.0
    for e0 in starts:
        context.SetTime(0.0)
        context.SetContinuousState(e0)
        simulator.Initialize()
        simulator.AdvanceTo(8.0)
        e = context.get_continuous_state_vector().CopyToVector()
        worst = max(worst, float(e @ s1.S @ e) / cert.rho)
    assert worst < 1e-3  # every run converged to the goal


def _inside(rng, cert, count):
    return np.concatenate([ellipsoid_points(rng, cert.S, cert.rho, count // 2, b)
                           for b in (False, True)])


def test_options_refuse_unknown_modes():
    with pytest.raises(ParameterError, match="saturation"):
        CertificateOptions(saturation="ignore")
    with pytest.raises(ParameterError, match="solver"):
        CertificateOptions(solver="mosek")
