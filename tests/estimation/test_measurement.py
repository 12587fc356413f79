"""The measurement model and the process noise: what is measured, checked on construction."""

import numpy as np
import pytest

from systems.errors import DimensionError, MatrixConditionError, ParameterError
from systems.estimation import MeasurementModel, ProcessNoise, measure_states, position_states
from systems.plants.catalog import make_plant


def test_measure_states_selects_the_named_rows():
    cartpole = make_plant("cartpole")
    model = measure_states(cartpole, position_states(cartpole), 0.01, sample_period=0.02)
    assert model.output_names == ("p", "theta")
    np.testing.assert_array_equal(model.C, [[1, 0, 0, 0], [0, 1, 0, 0]])
    np.testing.assert_array_equal(model.V, 0.01 * np.eye(2))
    assert model.sampled and model.simulated_covariance()[0, 0] == 0.01


def test_the_partial_measurements_of_the_paper_plants():
    assert position_states(make_plant("pendulum")) == ("theta",)
    assert position_states(make_plant("cart_pole_sdf")) == ("p", "theta")


def test_continuous_noise_is_held_with_its_density_over_the_interval():
    model = MeasurementModel([[1.0, 0.0]], [[2e-4]], noise_interval=0.01)
    assert model.simulated_covariance()[0, 0] == pytest.approx(2e-2)
    assert ProcessNoise(np.diag([0.0, 0.5]), 0.005).simulated_covariance()[1, 1] == 100.0


def test_bad_models_are_refused_with_the_fix():
    pendulum = make_plant("pendulum")
    with pytest.raises(ParameterError, match="choose from"):
        measure_states(pendulum, ("phi",), 0.01)
    with pytest.raises(MatrixConditionError):
        MeasurementModel([[1.0, 0.0]], [[0.0]])
    with pytest.raises(ParameterError, match="zero row"):
        MeasurementModel([[0.0, 0.0]], [[1.0]])
    with pytest.raises(DimensionError):
        MeasurementModel([[1.0, 0.0, 0.0]], [[1.0]]).check_plant(pendulum)
    with pytest.raises(MatrixConditionError):
        ProcessNoise(-np.eye(2))
    with pytest.raises(ParameterError):
        MeasurementModel([[1.0, 0.0]], [[1.0]], sample_period=0.0)


def pendulum_tip(x):
    """The pendulum's tip seen by a camera: (l sin theta, -l cos theta), l = 0.5 m."""
    return [0.5 * np.sin(x[0]), -0.5 * np.cos(x[0])]


def test_a_nonlinear_measurement_evaluates_and_differentiates_exactly():
    model = MeasurementModel.from_function(pendulum_tip, 2, 1e-4 * np.eye(2),
                                           output_names=("tip_x", "tip_y"))
    assert not model.linear and model.num_outputs == 2 and model.num_states == 2
    x = np.array([0.7, -1.2])
    np.testing.assert_allclose(model.output(x), [0.5 * np.sin(0.7), -0.5 * np.cos(0.7)])
    step = 1e-6
    numeric = np.column_stack([(model.output(x + step * e) - model.output(x - step * e))
                               / (2 * step) for e in np.eye(2)])
    np.testing.assert_allclose(model.jacobian(x), numeric, atol=1e-9)
    assert model.jacobians(np.zeros((2, 5))).shape == (5, 2, 2)
    system = model.drake_system()
    context = system.CreateDefaultContext()
    system.get_input_port(0).FixValue(context, x)
    np.testing.assert_allclose(system.get_output_port(0).Eval(context), model.output(x))
    with pytest.raises(ParameterError, match="numpy operations"):
        MeasurementModel.from_function(lambda x: [x[0].no_such_method()], 2, [[1.0]])
