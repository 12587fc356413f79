"""The LQG controller System: the tracker acts on the filter's estimate; the raw baseline."""

import numpy as np
import pytest

from systems.errors import IdentityMismatchError, ParameterError
from systems.estimation import (
    KalmanFilterOptions,
    MeasurementModel,
    ProcessNoise,
    design_lqg_tracker,
    stationary_costs,
)
from systems.lqr import TwoStageTrackerOptions
from systems.plants import Pendulum
from tests.estimation.cases import constant_reference, double_integrator


def _lqg(plant, sampled=False):
    return design_lqg_tracker(plant, constant_reference(plant, 1.0),
                              TwoStageTrackerOptions(np.eye(2), [[1.0]]),
                              MeasurementModel([[1.0, 0.0]], [[0.01]],
                                               sample_period=0.05 if sampled else None),
                              ProcessNoise(np.diag([0.0, 0.5])),
                              KalmanFilterOptions(np.diag([0.1, 0.1])))


def test_the_controller_applies_the_tracker_law_to_the_estimate():
    plant = double_integrator()
    lqg = _lqg(plant)
    controller = lqg.controller_system(plant)
    context = controller.CreateDefaultContext()
    controller.GetInputPort("y").FixValue(context, [0.3])
    x_hat = np.array([0.2, -0.4])
    estimator = controller.GetSubsystemByName("estimator")
    from_root = estimator.GetSubsystemByName("estimator_model").GetMyMutableContextFromRoot
    from_root(context).get_mutable_continuous_state_vector().SetFromVector(x_hat)
    context.SetTime(0.5)
    np.testing.assert_allclose(controller.GetOutputPort("x_hat").Eval(context), x_hat)
    np.testing.assert_allclose(controller.GetOutputPort("u").Eval(context),
                               lqg.tracker.control(0.5, x_hat), rtol=1e-9)
    # x_hat' = f(x_hat, u) + L (y - C x_hat): the filter's derivative, by hand.
    u = lqg.tracker.control(0.5, x_hat)
    expected = np.array([x_hat[1], u[0]]) + lqg.kalman.gain(0.5) @ (np.array([0.3]) - x_hat[:1])
    derivatives = controller.AllocateTimeDerivatives()
    controller.CalcTimeDerivatives(context, derivatives)
    np.testing.assert_allclose(derivatives.CopyToVector(), expected, rtol=1e-6)


def test_the_raw_baseline_takes_the_measured_states_and_the_reference_for_the_rest():
    plant = double_integrator()
    controller = _lqg(plant).controller_system(plant, "raw")
    context = controller.CreateDefaultContext()
    controller.GetInputPort("y").FixValue(context, [0.7])
    np.testing.assert_allclose(controller.GetOutputPort("x_hat").Eval(context), [0.7, 0.0])


def test_the_controller_refuses_another_plant_and_estimator():
    lqg = _lqg(double_integrator())
    with pytest.raises(IdentityMismatchError):
        lqg.controller_system(Pendulum(), "kalman")
    with pytest.raises(ParameterError):
        lqg.controller_system(double_integrator(), "luenberger")


def test_stationary_cost_forms_agree():
    """tr(S W) + tr(K^T R K P) = tr(Q P) + tr(S L V L^T) for the optimal K and L."""
    lqg = _lqg(double_integrator())
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    tracker, kalman = lqg.tracker, lqg.kalman
    C, V, W = kalman.measurement.C, kalman.measurement.V, kalman.process_noise.W
    costs = stationary_costs(A, B, tracker.Q, tracker.R, tracker.K_stage1, tracker.S_stage1,
                             kalman.steady_gain, C, V, W)
    L, P, S = kalman.steady_gain, kalman.steady_covariance, tracker.S_stage1
    other = np.trace(tracker.Q @ P) + np.trace(S @ L @ V @ L.T)
    assert costs["lqg"] == pytest.approx(other, rel=1e-9)
    assert costs["lqg"] == pytest.approx(costs["lqr"] + costs["estimation"])
