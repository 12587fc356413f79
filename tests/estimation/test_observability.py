"""An unobservable measurement model is refused, at the goal and along the reference."""

import numpy as np
import pytest

from systems.errors import UnobservableError
from systems.estimation import (
    KalmanFilterOptions,
    ProcessNoise,
    design_kalman_filter,
    measure_states,
    observability_gramian,
)
from systems.estimation.covariance import JacobianGrid
from systems.estimation.observability import check_observable_along
from systems.plants.catalog import make_plant
from tests.estimation.cases import constant_reference, double_integrator


def test_the_cart_pole_measuring_its_angle_only_is_refused_at_the_goal():
    cartpole = make_plant("cartpole")
    reference = constant_reference(cartpole, 1.0)
    goal = np.array([0.0, np.pi, 0.0, 0.0])
    with pytest.raises(UnobservableError, match="add a row to C") as raised:
        design_kalman_filter(cartpole, reference, measure_states(cartpole, ("theta",), 0.01),
                             ProcessNoise(np.eye(4)), KalmanFilterOptions(np.eye(4)),
                             goal_state=goal, goal_input=[0.0])
    assert raised.value.where == "goal" and raised.value.rank < 4
    assert "p" in str(raised.value)  # the cart's position is the direction never seen


def test_measuring_the_velocity_of_a_double_integrator_is_refused_along_the_reference():
    plant = double_integrator()
    grid = JacobianGrid(lambda t: np.array([[[0.0, 1.0], [0.0, 0.0]]] * len(t)), 0.0, 1.0, 0.01)
    with pytest.raises(UnobservableError, match="Measure more states") as raised:
        check_observable_along(plant, grid, [[0.0, 1.0]])
    assert raised.value.where == "reference" and raised.value.rank == 1
    # Measuring the position: the Gramian is the closed form int_0^1 [1 s; s s^2] ds.
    gramian = observability_gramian(grid, [[1.0, 0.0]])
    np.testing.assert_allclose(gramian, [[1.0, 0.5], [0.5, 1.0 / 3.0]], rtol=1e-10)


def test_the_pendulum_measuring_its_angle_is_accepted(pendulum, pendulum_reference):
    design = design_kalman_filter(pendulum, pendulum_reference,
                                  measure_states(pendulum, ("theta",), 1e-4),
                                  ProcessNoise(np.diag([0.0, 0.05])),
                                  KalmanFilterOptions(np.diag([0.01, 0.04])))
    assert design.steady_gain.shape == (2, 1)
