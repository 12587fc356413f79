"""RK4 forward sensitivities against central differences of the flow."""

import numpy as np
import pytest

from systems.plants import Pendulum
from systems.plants.cart_pole import cartpole
from systems.trajopt import TrajectoryProblem
from systems.trajopt.dynamics import dynamics_derivatives
from systems.trajopt.rk4_sensitivity import rk4_sensitivity

STEP = 1e-6
TOLERANCE = 1e-6


def _problem(plant):
    return TrajectoryProblem(plant=plant, num_segments=5, initial_state=np.zeros(plant.n),
                             goal_state=np.zeros(plant.n), final_time=1.0,
                             state_weight=np.eye(plant.n))


@pytest.mark.parametrize("free", [False, True])
@pytest.mark.parametrize("plant", [Pendulum(), cartpole()], ids=lambda p: p.name)
def test_sensitivities_and_cost_gradient_match_differences(plant, free):
    problem = _problem(plant)
    dynamics = dynamics_derivatives(plant)
    rng = np.random.default_rng(2)
    X, U = rng.normal(size=(3, plant.n)), rng.normal(size=(3, plant.m))
    t_f = 1.0

    def flow(X, U, t_f):
        return rk4_sensitivity(dynamics, problem, X, U, t_f / 5, 3, free, True)

    exact = flow(X, U, t_f)
    params = [("x", i) for i in range(plant.n)] + [("u", j) for j in range(plant.m)]
    params += [("t", 0)] if free else []
    for column, (kind, i) in enumerate(params):
        def shifted(delta, kind=kind, i=i):
            Xs, Us, ts = X.copy(), U.copy(), t_f
            if kind == "x":
                Xs[:, i] += delta
            elif kind == "u":
                Us[:, i] += delta
            else:
                ts += delta
            return flow(Xs, Us, ts)

        plus, minus = shifted(STEP), shifted(-STEP)
        numeric = (plus.states[-1] - minus.states[-1]) / (2 * STEP)
        np.testing.assert_allclose(exact.sensitivities[-1][:, :, column], numeric, atol=TOLERANCE)
        cost = (plus.cost - minus.cost) / (2 * STEP)
        np.testing.assert_allclose(exact.cost_gradient[:, column], cost, atol=TOLERANCE)
