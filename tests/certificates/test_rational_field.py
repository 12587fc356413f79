"""The acrobot (a rational field, Cramer's rule) certified by multiplying V' through by its
denominator det M(q) > 0, against the true saturated field and thousands of saturated runs."""

import numpy as np
import pytest
from pydrake.solvers import MathematicalProgram
from pydrake.symbolic import Variable, cos, sin

from systems.box import Box
from systems.certificates import METHOD_CLEARED, certify_stage1_region
from systems.certificates.denominator import cleared, common_denominator
from systems.certificates.law_pieces import LocalLoop, law_pieces
from systems.certificates.level_set_program import check_level
from systems.certificates.sampled_check import ellipsoid_points, lyapunov_rate
from systems.lqr import design_stage1
from systems.plants import Plant
from systems.plants.catalog import make_plant


def test_cleared_field_equals_denominator_times_field():
    x, y = Variable("x"), Variable("y")
    d = 2.0 + cos(y)
    e = (x * sin(y) + 3.0) / d + 4.0 * x * ((1.0 + x) / d) + 5.0 * x
    assert common_denominator([e, x]).EqualTo(d)
    c = cleared(e, d)
    assert common_denominator([c]) is None  # no division left
    rng = np.random.default_rng(0)
    for xv, yv in rng.uniform(-2.0, 2.0, (20, 2)):
        env = {x: xv, y: yv}
        assert c.Evaluate(env) == pytest.approx(d.Evaluate(env) * e.Evaluate(env), rel=1e-12)
    assert common_denominator([x / d, x / (3.0 + y)]) is None  # two denominators


def _acrobot_loop():
    plant = make_plant("acrobot_system")
    s1 = design_stage1(plant, [np.pi, 0.0, 0.0, 0.0], np.zeros(1),
                       np.diag([10.0, 10.0, 1.0, 1.0]), np.array([[1.0]]))
    loop = LocalLoop(x_c=s1.x_f, xdot_c=np.zeros(4), u_c=s1.u_f, K=s1.K, S=s1.S,
                     S_dot=np.zeros((4, 4)))
    return plant, s1, loop


def _rk4_saturated(plant, s1, X, lower, upper, dt, steps):
    def field(X):
        U = np.clip(s1.u_f[None, :] - (X - s1.x_f) @ s1.K.T, lower, upper)
        return plant.f_batch(X, U)

    for _ in range(steps):
        k1 = field(X)
        k2 = field(X + 0.5 * dt * k1)
        k3 = field(X + 0.5 * dt * k2)
        k4 = field(X + dt * k3)
        X = X + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return X


@pytest.mark.slow
def test_acrobot_level_is_certified_and_every_saturated_run_from_it_converges():
    plant, s1, loop = _acrobot_loop()
    lower, upper = plant.input_box.lower, plant.input_box.upper
    z = MathematicalProgram().NewIndeterminates(4, "z")
    pieces = law_pieces(plant, loop, z, "restrict", lower, upper, clear_denominator=True)
    assert pieces[0].denominator is not None  # det M(q2) found and cleared
    rho = 0.005
    level = check_level(pieces, loop, z, rho, "sublevel")
    assert level.certified and level.margin > 0
    rng = np.random.default_rng(8)
    offsets = np.concatenate([ellipsoid_points(rng, s1.S, rho, 2000, b) for b in (False, True)])
    assert np.max(lyapunov_rate(plant, loop, lower, upper, offsets)) < 0  # the true field
    # 4000 runs of the saturated loop (RK4, an integrator independent of the SOS program)
    slowest = -np.max(np.linalg.eigvals(plant.jacobians(s1.x_f, s1.u_f)[0]
                                        - plant.jacobians(s1.x_f, s1.u_f)[1] @ s1.K).real)
    T = 12.0 / slowest
    X = _rk4_saturated(plant, s1, s1.x_f + offsets, lower, upper, 2e-3, int(np.ceil(T / 2e-3)))
    d = X - s1.x_f
    assert np.max(np.einsum("ki,ij,kj->k", d, s1.S, d)) < 1e-3 * rho


def test_rational_scalar_plant_region_is_the_analytic_one():
    """x' = (x^3 + u) / (2 + cos x): at 0, A = 0, B = 1/3, so Q = R = 1 give S = 3, K = 1 and
    V' = 6 x (x^3 - x) / (2 + cos x) < 0 exactly where x^2 < 1: rho = S = 3."""
    plant = Plant("rational_cubic", lambda x, u: [(x[0] ** 3 + u[0]) / (2.0 + np.cos(x[0]))],
                  ("x",), ("u",), Box([-50.0], [50.0]))
    s1 = design_stage1(plant, [0.0], [0.0], np.eye(1), np.eye(1))
    np.testing.assert_allclose([s1.K[0, 0], s1.S[0, 0]], [1.0, 3.0], atol=1e-9)
    cert = certify_stage1_region(plant, s1.x_f, s1.u_f, s1.K, s1.S, [-50.0], [50.0])
    assert cert.certified and cert.method == METHOD_CLEARED
    assert 3.0 * (1 - 2 * 0.02) <= cert.rho <= 3.0
