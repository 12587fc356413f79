"""TrajectoryProblem: validation errors name the argument, derived quantities are right."""

import pickle

import numpy as np
import pytest

from systems.box import Box
from systems.errors import (
    DimensionError,
    MatrixConditionError,
    ParameterError,
    ParameterTypeError,
)
from systems.plants import Pendulum
from systems.trajopt import PathConstraint, TrajectoryProblem, circular_obstacle
from systems.trajopt.catalog import pendulum_swing_up


def _problem(**changes):
    values = dict(plant=Pendulum(), initial_state=[0.0, 0.0], goal_state=[np.pi, 0.0])
    values.update(changes)
    return TrajectoryProblem(**values)


def test_goal_outside_the_state_bounds_raises():
    with pytest.raises(ParameterError, match="goal_state.*outside the state bounds"):
        _problem(state_box=Box([-1.0, -5.0], [1.0, 5.0]))


def test_fewer_than_two_segments_raises():
    with pytest.raises(ParameterError, match="num_segments must be >= 2"):
        _problem(num_segments=1)
    with pytest.raises(ParameterError, match="integer"):
        _problem(num_segments=2.5)


def test_inverted_final_time_bounds_raise():
    with pytest.raises(ParameterError, match="inverted"):
        _problem(final_time_bounds=(3.0, 1.0))


def test_wrong_dimension_of_x0_raises():
    with pytest.raises(DimensionError, match="initial_state must have shape \\(2,\\)"):
        _problem(initial_state=[0.0, 0.0, 0.0])


def test_endpoint_given_twice_or_never_raises():
    with pytest.raises(ParameterError, match="exactly one of initial_state and initial_box"):
        _problem(initial_box=Box([-1, -1], [1, 1]))
    with pytest.raises(ParameterError, match="exactly one of goal_state and goal_box"):
        _problem(goal_state=None)


def test_weights_are_checked():
    with pytest.raises(MatrixConditionError, match="input_weight must be positive definite"):
        _problem(input_weight=[[0.0]])
    with pytest.raises(DimensionError, match="state_weight"):
        _problem(state_weight=np.eye(3))
    with pytest.raises(ParameterError, match="time_weight"):
        _problem(time_weight=-1.0)


def test_derived_quantities():
    p = pendulum_swing_up()
    assert p.free_final_time and p.time_weight == 0.1
    assert p.num_segments == 20
    np.testing.assert_array_equal(p.input_box.upper, [5.0])
    fixed = pendulum_swing_up(fixed_time=True)
    assert fixed.t_f_lower == fixed.t_f_upper == 1.9514
    assert p.running_cost(np.zeros(2), np.array([2.0])) == 4.0
    q = _problem(state_weight=np.diag([1.0, 0.0]))
    assert q.running_cost(np.array([np.pi + 1.0, 0.0]), np.array([0.0])) == pytest.approx(1.0)


def test_circular_obstacle_is_negative_inside():
    c = circular_obstacle([1.0, 0.0], 0.5)
    assert c.evaluate(np.array([1.0, 0.0]), np.zeros(1))[0] == pytest.approx(-0.25)
    assert c.evaluate(np.array([2.0, 0.0]), np.zeros(1))[0] == pytest.approx(0.75)
    with pytest.raises(ParameterError, match="radius"):
        circular_obstacle([0.0, 0.0], -1.0)


def test_a_circular_obstacle_pickles_for_worker_processes():
    """Monte-Carlo workers (start method forkserver) and multi-start workers receive it."""
    c = circular_obstacle([1.0, 0.5], 0.5, state_indices=(1, 0), margin=0.1)
    copy = pickle.loads(pickle.dumps(c))
    x = np.array([0.5, 2.0])  # (x_1 - 1)^2 + (x_0 - 0.5)^2 - 0.25
    assert copy.evaluate(x, np.zeros(1))[0] == c.evaluate(x, np.zeros(1))[0] == 0.75
    assert (copy.name, copy.margin) == ("obstacle", 0.1)


def test_final_input_is_validated():
    assert np.array_equal(_problem(final_input=[0.0]).final_input, [0.0])
    with pytest.raises(DimensionError, match="final_input"):
        _problem(final_input=[0.0, 1.0])
    with pytest.raises(ParameterError, match="final_input .* outside the input bounds"):
        _problem(final_input=[6.0])


@pytest.mark.parametrize("changes, error, match", [
    (dict(goal_state=[np.nan, 0.0]), ParameterError, "goal_state must not contain NaN"),
    (dict(initial_state=[0.0, np.inf]), ParameterError, "initial_state"),
    (dict(num_segments="20"), ParameterTypeError, "num_segments must be an integer"),
    (dict(final_time="2"), ParameterTypeError, "final_time must be a real number"),
    (dict(final_time=np.nan), ParameterError, "final_time"),
    (dict(time_weight=np.nan), ParameterError, "time_weight"),
    (dict(final_time_bounds=(np.nan, 3.0)), ParameterError, "final_time_bounds"),
    (dict(final_time_bounds=3.0), ParameterTypeError, "final_time_bounds must be a pair"),
    (dict(final_time_guess="1"), ParameterTypeError, "final_time_guess"),
    (dict(path_points_per_segment=-1), ParameterError, "path_points_per_segment"),
    (dict(path_points_per_segment=1.5), ParameterTypeError, "path_points_per_segment"),
    (dict(plant="pendulum"), ParameterTypeError, "TrajectoryProblem.plant"),
    (dict(state_box=[0.0, 1.0]), ParameterTypeError, "TrajectoryProblem.state_box"),
    (dict(path_constraints=circular_obstacle([1.0, 0.0], 0.5)), ParameterTypeError,
     "path_constraints must be a tuple"),
])
def test_non_finite_and_wrong_typed_fields_are_refused(changes, error, match):
    with pytest.raises(error, match=match):
        _problem(**changes)


def test_path_constraint_fields_are_checked():
    with pytest.raises(ParameterError, match="margin"):
        circular_obstacle([0.0, 0.0], 1.0, margin=-0.1)
    with pytest.raises(ParameterError, match="center"):
        circular_obstacle([np.nan, 0.0], 1.0)
    with pytest.raises(ParameterTypeError, match="callable"):
        PathConstraint("h", function=3.0)
