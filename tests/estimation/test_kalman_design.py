"""The filter covariance against closed forms: the Riccati ODE through its Hamiltonian, the
steady states of scalar and double-integrator plants, the sampled recursion by hand."""

import numpy as np
import pytest
from pydrake.systems.analysis import DiscreteTimeApproximation
from pydrake.systems.estimators import SteadyStateKalmanFilter
from pydrake.systems.primitives import LinearSystem

from systems.errors import DimensionError, MatrixConditionError, SolverFailedError
from systems.estimation import (
    KalmanFilterOptions,
    MeasurementModel,
    ProcessNoise,
    design_kalman_filter,
)
from tests.estimation.cases import constant_reference, double_integrator, scalar_plant


def _expm(H: np.ndarray, t: float) -> np.ndarray:
    """e^{H t} from Drake (the A of the exact discretization), independent of the design's."""
    size = H.shape[0]
    system = LinearSystem(H, np.zeros((size, 1)), np.eye(size), np.zeros((size, 1)))
    return np.asarray(DiscreteTimeApproximation(system, t).A())


def _hamiltonian_solution(A, C, V, W, P0, t) -> np.ndarray:
    """P(t) = Y X^{-1} with [X; Y]' = [[-A^T, C^T V^-1 C], [W, A]] [X; Y], X(0) = I, Y(0) = P0."""
    n = A.shape[0]
    H = np.block([[-A.T, C.T @ np.linalg.solve(V, C)], [W, A]])
    phi = _expm(H, t)
    X = phi[:n, :n] + phi[:n, n:] @ P0
    Y = phi[n:, :n] + phi[n:, n:] @ P0
    return Y @ np.linalg.inv(X)


def test_continuous_covariance_is_the_riccati_closed_form_and_joins_drakes_steady_state():
    plant = double_integrator()
    w, v = 0.5, 0.01
    A, C, V, W = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[1.0, 0.0]]), np.array([[v]]), \
        np.diag([0.0, w])
    P0 = np.diag([0.2, 0.1])
    design = design_kalman_filter(plant, constant_reference(plant, 1.5), MeasurementModel(C, V),
                                  ProcessNoise(W), KalmanFilterOptions(P0))
    for t in (0.05, 0.3, 1.0, 1.5):
        exact = _hamiltonian_solution(A, C, V, W, P0, t)
        np.testing.assert_allclose(design.covariance(t), exact, rtol=1e-6, atol=1e-10)
        np.testing.assert_allclose(design.gain(t - 1e-9), exact @ C.T / v, rtol=1e-5)
    # The steady state: the textbook gain of a double integrator, and Drake's filter.
    ratio = w / v
    np.testing.assert_allclose(design.steady_gain.ravel(),
                               [np.sqrt(2.0) * ratio ** 0.25, np.sqrt(ratio)], rtol=1e-9)
    np.testing.assert_allclose(design.steady_gain, SteadyStateKalmanFilter(A, C, W, V),
                               rtol=1e-12)
    np.testing.assert_allclose(design.steady_covariance @ C.T / v, design.steady_gain, rtol=1e-9)
    # From t_f on the gain is Drake's and the covariance under it settles to the ARE's.
    np.testing.assert_array_equal(design.gain(1.5), design.steady_gain)
    np.testing.assert_allclose(design.covariance(1.5 + 5.0), design.steady_covariance,
                               rtol=1e-6)


def test_scalar_steady_state_is_the_closed_form():
    a, w, v = 1.0, 0.3, 0.02
    design = design_kalman_filter(scalar_plant(a), constant_reference(scalar_plant(a), 0.5),
                                  MeasurementModel([[1.0]], [[v]]), ProcessNoise([[w]]),
                                  KalmanFilterOptions([[0.0]]))
    P_inf = v * (a + np.sqrt(a * a + w / v))
    assert design.steady_covariance[0, 0] == pytest.approx(P_inf, rel=1e-10)
    assert design.steady_gain[0, 0] == pytest.approx(P_inf / v, rel=1e-10)


def test_sampled_covariance_is_the_scalar_recursion_and_its_steady_state():
    a, w, v, Ts = 1.0, 0.3, 0.02, 0.1
    plant = scalar_plant(a)
    design = design_kalman_filter(plant, constant_reference(plant, 1.0),
                                  MeasurementModel([[1.0]], [[v]], sample_period=Ts),
                                  ProcessNoise([[w]]), KalmanFilterOptions([[0.5]]))
    phi2 = np.exp(2 * a * Ts)
    Wd = w * (phi2 - 1.0) / (2 * a)
    prior = 0.5
    assert design.sample_times.size == 10
    for k, t_k in enumerate(design.sample_times):
        gain = prior / (prior + v)
        posterior = (1 - gain) * prior
        assert design.gain(t_k)[0, 0] == pytest.approx(gain, rel=1e-9), k
        assert design.covariance(t_k)[0, 0] == pytest.approx(posterior, rel=1e-7), k
        prior = phi2 * posterior + Wd
    b = v * (1 - phi2) - Wd
    steady = (-b + np.sqrt(b * b + 4 * Wd * v)) / 2
    assert design.steady_covariance[0, 0] == pytest.approx(steady, rel=1e-9)
    assert design.steady_gain[0, 0] == pytest.approx(steady / (steady + v), rel=1e-9)
    late = 1.0 + 4.0
    assert design.covariance(late)[0, 0] == pytest.approx(steady * v / (steady + v), rel=1e-6)
    assert design.covariance(late + 0.5 * Ts)[0, 0] > design.covariance(late)[0, 0]


def test_bad_designs_are_refused():
    plant = double_integrator()
    reference = constant_reference(plant, 1.0)
    measurement = MeasurementModel([[1.0, 0.0]], [[0.01]])
    with pytest.raises(MatrixConditionError):
        design_kalman_filter(plant, reference, measurement, ProcessNoise(np.eye(2)),
                             KalmanFilterOptions(-np.eye(2)))
    with pytest.raises(DimensionError):
        design_kalman_filter(plant, reference, measurement, ProcessNoise(np.eye(3)),
                             KalmanFilterOptions(np.eye(2)))
    with pytest.raises(DimensionError):
        design_kalman_filter(plant, reference, MeasurementModel([[1.0]], [[0.01]]),
                             ProcessNoise(np.eye(2)), KalmanFilterOptions(np.eye(2)))


def test_a_linear_h_given_as_a_function_gives_the_design_of_its_matrix():
    plant = double_integrator()
    reference = constant_reference(plant, 1.0)
    noise, options = ProcessNoise(np.diag([0.0, 0.5])), KalmanFilterOptions(np.diag([0.2, 0.1]))
    for period in (None, 0.1):
        by_matrix = design_kalman_filter(plant, reference,
                                         MeasurementModel([[1.0, 0.0]], [[0.01]], period),
                                         noise, options)
        by_function = design_kalman_filter(
            plant, reference, MeasurementModel.from_function(lambda x: [x[0]], 2, [[0.01]],
                                                             period), noise, options)
        for t in (0.0, 0.35, 0.8, 3.0):
            np.testing.assert_allclose(by_function.covariance(t), by_matrix.covariance(t),
                                       rtol=1e-12, atol=1e-15)
            np.testing.assert_allclose(by_function.gain(t), by_matrix.gain(t), rtol=1e-6)


def test_a_stiff_riccati_equation_gets_finer_steps_and_keeps_its_closed_form():
    """V small against P0: the first RK4 step (h lambda = 2 h P0 / V = 4) diverges; halved, the
    covariance is the closed form again."""
    a, w, v, p0 = -1.0, 1.0, 1e-4, 0.1
    plant = scalar_plant(a)
    options = KalmanFilterOptions([[p0]], riccati_step=0.002)
    design = design_kalman_filter(plant, constant_reference(plant, 0.2),
                                  MeasurementModel([[1.0]], [[v]]), ProcessNoise([[w]]), options)
    for t in (0.001, 0.01, 0.1, 0.2):
        exact = _hamiltonian_solution(np.array([[a]]), np.eye(1), np.array([[v]]),
                                      np.array([[w]]), np.array([[p0]]), t)
        np.testing.assert_allclose(design.covariance(t), exact, rtol=1e-5)
    hopeless = KalmanFilterOptions([[1e4]], riccati_step=0.002)  # 2 P0 / V = 2e8 per second
    with pytest.raises(SolverFailedError, match="too stiff.*raise V"):
        design_kalman_filter(plant, constant_reference(plant, 0.2),
                             MeasurementModel([[1.0]], [[v]]), ProcessNoise([[w]]), hopeless)


def test_the_gain_follows_the_fast_fall_of_a_large_prior():
    """P0 large against V (the full compare tube's cart-pole: rate 2 P0 / V = 2400 / s): P falls
    to a tenth within milliseconds, and L(t) follows the closed form P(t) / V there (its
    spline once overshot to -1.5 P0 / V between knots 0.01 s apart)."""
    a, w, v, p0 = -1.0, 1e-3, 1e-6, 1.2e-3
    plant = scalar_plant(a)
    design = design_kalman_filter(plant, constant_reference(plant, 0.3),
                                  MeasurementModel([[1.0]], [[v]]), ProcessNoise([[w]]),
                                  KalmanFilterOptions([[p0]]))
    for t in np.linspace(0.0005, 0.03, 60):
        exact = _hamiltonian_solution(np.array([[a]]), np.eye(1), np.array([[v]]),
                                      np.array([[w]]), np.array([[p0]]), t)
        np.testing.assert_allclose(design.gain(t), exact / v, rtol=2e-3)
    assert design.gain_trajectory.get_number_of_segments() < 200  # knots where P moves fast
