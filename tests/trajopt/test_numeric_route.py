"""Trajectory optimization of a numeric-route plant: the same optimum as the symbolic route."""

import numpy as np
import pytest

from systems.plants import Plant
from systems.plants.models import model_path
from systems.trajopt import (
    CollocationOptions,
    MultipleShootingOptions,
    OrthogonalCollocationOptions,
    PathConstraint,
    SingleShootingOptions,
    TrajectoryProblem,
    solve_trajectory,
)
from systems.trajopt.dynamics import DynamicsDerivatives, dynamics_derivatives
from systems.trajopt.rk4_sensitivity import rk4_sensitivity

AGREEMENT = 1e-9
"""Relative agreement of the two routes' optima (their derivatives agree to rounding)."""


def _speed_limit(x, u):
    return [100.0 - x[1] * x[1]]


def _swing_up(plant, path_points: int = 0, state_cost: bool = True, segments: int = 10):
    return TrajectoryProblem(
        plant=plant, num_segments=segments, initial_state=np.zeros(2),
        goal_state=np.array([np.pi, 0.0]), final_time=None, final_time_bounds=(1.0, 5.0),
        final_time_guess=3.0, time_weight=1.0,
        state_weight=np.diag([0.1, 0.01]) if state_cost else np.zeros((2, 2)),
        path_constraints=(PathConstraint("speed", _speed_limit),),
        path_points_per_segment=path_points)


@pytest.fixture(scope="module")
def pendulums():
    path = model_path("pendulum.urdf")
    return (Plant.from_multibody(path, route="symbolic"),
            Plant.from_multibody(path, route="numeric"))


def test_numeric_derivatives_and_flow_equal_the_generated_ones():
    path = model_path("cart_double_pendulum.urdf")
    symbolic = Plant.from_multibody(path, route="symbolic")
    numeric = Plant.from_multibody(path, route="numeric")
    generated, drake = DynamicsDerivatives(symbolic, "generated"), dynamics_derivatives(numeric)
    assert drake.source == "numeric" and not drake.mask[:3, 6:].any()  # q' = v has no u
    rng = np.random.default_rng(4)
    X, U = rng.uniform(-1, 1, (6, 7)), rng.uniform(-2, 2, (2, 7))
    for ours, theirs in zip(drake(X, U), generated(X, U), strict=True):
        np.testing.assert_allclose(ours, theirs, rtol=AGREEMENT, atol=AGREEMENT)
    problem = TrajectoryProblem(plant=numeric, num_segments=4, initial_state=np.zeros(6),
                                goal_state=np.zeros(6), final_time=None)
    for free in (False, True):
        ours = rk4_sensitivity(drake, problem, X.T, U.T, 0.1, 3, free)
        theirs = rk4_sensitivity(generated, problem, X.T, U.T, 0.1, 3, free)
        np.testing.assert_allclose(ours.states, theirs.states, rtol=AGREEMENT, atol=AGREEMENT)
        np.testing.assert_allclose(ours.sensitivities, theirs.sensitivities, rtol=AGREEMENT,
                                   atol=AGREEMENT)


SLOW = pytest.mark.slow  # Drake's AutoDiffXd at every point: seconds per solve


@pytest.mark.parametrize("options, path_points, state_cost, segments", [
    (CollocationOptions(derivatives="drake"), 0, False, 10),
    pytest.param(OrthogonalCollocationOptions(points="radau"), 0, True, 12, marks=SLOW),
    pytest.param(CollocationOptions(), 1, True, 10, marks=SLOW),
    pytest.param(SingleShootingOptions(), 0, False, 10, marks=SLOW),
    pytest.param(MultipleShootingOptions(), 0, False, 10, marks=SLOW),
])
def test_every_method_finds_the_symbolic_routes_optimum(pendulums, options, path_points,
                                                        state_cost, segments):
    symbolic, numeric = (solve_trajectory(_swing_up(p, path_points, state_cost, segments),
                                          options) for p in pendulums)
    assert symbolic.quality == numeric.quality == "solved"
    assert abs(numeric.cost - symbolic.cost) <= AGREEMENT * abs(symbolic.cost)
    # the optimum is flat (SNOPT's optimality tolerance 1e-6): states agree less tightly
    np.testing.assert_allclose(numeric.states, symbolic.states, atol=1e-4)


@pytest.mark.parametrize("model, goal", [
    ("package://drake/examples/multibody/cart_pole/cart_pole.sdf", [0.5, 0.0, 0.0, 0.0]),
    ("package://drake/examples/acrobot/Acrobot.urdf", [0.3, -0.2, 0.0, 0.0]),
    ("cart_double_pendulum.urdf", [0.4, 0.2, -0.1, 0.0, 0.0, 0.0]),
])
def test_the_other_models_reach_the_symbolic_routes_optimum(model, goal):
    model = str(model_path(model)) if "://" not in model else model
    costs = []
    for route in ("symbolic", "numeric"):
        plant = Plant.from_multibody(model, route=route)
        problem = TrajectoryProblem(plant=plant, num_segments=10, initial_state=np.zeros(plant.n),
                                    goal_state=np.array(goal), final_time=1.5)
        reference = solve_trajectory(problem, CollocationOptions())
        assert reference.quality == "solved", reference.quality_detail
        costs.append(reference.cost)
    assert abs(costs[1] - costs[0]) <= AGREEMENT * abs(costs[0])
