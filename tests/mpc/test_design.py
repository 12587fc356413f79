"""The MPC design's sampled model against independent computations: Drake's discretization of
a LinearSystem, a Drake simulation of the plant under the held input, finite differences of a
path constraint (the cart-pole's track, a plant the paper does not have)."""

import numpy as np
from pydrake.systems.analysis import DiscreteTimeApproximation, Simulator
from pydrake.systems.primitives import LinearSystem

from systems.mpc import MpcOptions, design_mpc, zero_order_hold
from systems.mpc.design import linearized_path, matrix_exponential
from systems.plants.cart_pole import cart_pole_sdf
from systems.trajopt.catalog import cart_pole_sdf_swing_up, cart_pole_track_constraint


def test_zero_order_hold_equals_drakes_discretization():
    rng = np.random.default_rng(3)
    A, B = rng.normal(size=(4, 4)) * 3.0, rng.normal(size=(4, 2))
    dt = 0.07
    drake = DiscreteTimeApproximation(LinearSystem(A, B, np.eye(4), np.zeros((4, 2))), dt)
    Ad, Bd = zero_order_hold(A[None], B[None], dt)
    np.testing.assert_allclose(Ad[0], drake.A(), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(Bd[0], drake.B(), rtol=1e-12, atol=1e-12)
    # exp(M) for a large M: scaling and squaring
    M = np.diag([3.0, -40.0])
    np.testing.assert_allclose(matrix_exponential(M), np.diag(np.exp([3.0, -40.0])),
                               rtol=1e-12, atol=1e-25)


def _one_sample(plant, x, u, dt):
    system = plant.drake_system()
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    context.SetContinuousState(x)
    system.get_input_port(0).FixValue(context, u)
    simulator.get_mutable_integrator().set_target_accuracy(1e-12)
    simulator.get_mutable_integrator().set_maximum_step_size(dt / 100)
    simulator.AdvanceTo(dt)
    return context.get_continuous_state_vector().CopyToVector()


def test_sampled_model_predicts_the_plant(paper_pendulum, paper_tracker):
    """x̄_k + δx_{k+1} from the sampled model vs a Drake simulation of the plant under the
    held input: the defect c_k makes the zero deviation exact; A^d, B^d, the hold of the
    linearization at the sample's start, are the flow's derivatives to O(dt^2) (the error
    at a fixed deviation falls by about 4 when dt halves)."""
    dx, du = np.array([2e-3, -4e-3]), np.array([0.01])
    errors = []
    for dt in (0.02, 0.01):
        design = design_mpc(paper_pendulum, paper_tracker, MpcOptions(dt, 5))
        worst = 0.0
        for t in (0.2, 0.8, 1.6):
            k = design.index(t)
            for deviation, step in ((np.zeros(2), np.zeros(1)), (dx, du)):
                x = _one_sample(paper_pendulum, design.x_ref[k] + deviation,
                                design.u_ref[k] + step, dt)
                predicted = design.Ad[k] @ deviation + design.Bd[k] @ step + design.c[k]
                gap = np.max(np.abs(predicted - (x - design.x_ref[k + 1])))
                if not deviation.any():
                    assert gap < 1e-9
                worst = max(worst, gap)
        errors.append(worst)
        assert np.max(np.abs(design.c[design.times >= paper_tracker.t_f])) < 1e-12
    assert errors[1] < errors[0] / 3.0


def test_path_constraint_linearization_matches_finite_differences():
    plant = cart_pole_sdf()
    track = cart_pole_track_constraint()
    rng = np.random.default_rng(5)
    X, U = rng.uniform(-1.0, 1.0, (6, 4)), rng.uniform(-5, 5, (6, 1))
    value, hx, hu = linearized_path((track,), X, U)
    h = 1e-6
    for k in range(6):
        assert np.isclose(value[k, 0], track.evaluate(X[k], U[k])[0])
        for i in range(plant.n):
            e = np.zeros(plant.n)
            e[i] = h
            fd = (track.evaluate(X[k] + e, U[k]) - track.evaluate(X[k] - e, U[k]))[0] / (2 * h)
            assert np.isclose(hx[k, 0, i], fd, atol=1e-6)
    np.testing.assert_array_equal(hu, 0.0)


def test_options_for_a_problem_take_its_state_box_and_path_constraints():
    plant = cart_pole_sdf()
    problem = cart_pole_sdf_swing_up(plant, False)
    track = cart_pole_track_constraint()
    options = MpcOptions.for_problem(problem, 0.02, 30, path_constraints=(track,))
    assert options.state_box is problem.state_box and options.horizon == 30
    assert options.path_constraints == tuple(problem.path_constraints) + (track,)
