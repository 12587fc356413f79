"""The tracking judge checks the problem's constraints on the simulated trajectory, every step."""

import dataclasses
import math

import numpy as np
import pytest

from diagrams.closed_loop import TrackingClosedLoopFactory
from diagrams.initial_states import samples_around_reference
from diagrams.monte_carlo import MonteCarloOptions, run_monte_carlo
from diagrams.monte_carlo.records import STAGE_JUDGE, LoggedSignal, RunRecord
from diagrams.tracking_judge import TrackingJudge
from systems.box import Box
from systems.errors import DimensionError, ParameterError, ParameterTypeError
from systems.lqr.tracker import TwoStageTrackerOptions, design_two_stage_tracker
from systems.plants import Plant
from systems.trajopt import (
    CollocationOptions,
    PathConstraint,
    TrajectoryProblem,
    circular_obstacle,
    solve_trajectory,
)

CENTER, RADIUS = (1.0, 0.0), 0.3
GOAL_TOLERANCE = 5e-2
RUNS = 60


def _planar_double_integrator(x, u):
    return [x[2], x[3], u[0], u[1]]


@pytest.fixture(scope="module")
def around_a_disc():
    """A double integrator in the plane steered around a disc (h >= 0 at the knots only)."""
    plant = Plant("planar_double_integrator", _planar_double_integrator,
                  ("px", "py", "vx", "vy"), ("ax", "ay"), Box([-2.0, -2.0], [2.0, 2.0]))
    problem = TrajectoryProblem(
        plant=plant, num_segments=20, initial_state=np.array([0.0, 0.05, 0.0, 0.0]),
        goal_state=np.array([2.0, 0.0, 0.0, 0.0]), final_time=3.0,
        path_constraints=(circular_obstacle(CENTER, RADIUS),), final_input=np.zeros(2))
    reference = solve_trajectory(problem, CollocationOptions())
    tracker = design_two_stage_tracker(plant, reference,
                                       TwoStageTrackerOptions(Q=np.eye(4), R=np.eye(2)))
    samples = samples_around_reference(reference, 0.1, RUNS, np.random.default_rng(1),
                                       end_time=reference.t_f + 3.0)
    return problem, tracker, samples


def _distance_to_center(record) -> np.ndarray:
    states = record.signals["state"].values
    return np.hypot(states[0] - CENTER[0], states[1] - CENTER[1])


@pytest.mark.slow
def test_runs_that_enter_the_disc_are_not_successes(around_a_disc):
    problem, tracker, samples = around_a_disc
    factory = TrackingClosedLoopFactory(problem.plant, tracker)
    options = MonteCarloOptions(workers=2, chunk_size=15, keep_trajectories=RUNS)
    blind = run_monte_carlo(factory, TrackingJudge.for_tracker(tracker, GOAL_TOLERANCE), samples,
                            options)
    judge = TrackingJudge.for_tracker(tracker, GOAL_TOLERANCE, problem.path_constraints)
    result = run_monte_carlo(factory, judge, samples, options)
    assert blind.success_rate == 1.0  # what the judge said before it looked at the disc
    entered = np.array([np.min(_distance_to_center(r)) < RADIUS for r in result.trajectories])
    assert 0 < np.count_nonzero(entered) < RUNS
    np.testing.assert_array_equal(result.success, ~entered)
    margins = result.metric("min_path_margin")
    closest = np.array([np.min(_distance_to_center(r)) for r in result.trajectories])
    np.testing.assert_allclose(margins, closest**2 - RADIUS**2, atol=1e-12)


def test_avoid_boxes_are_checked_at_every_step(around_a_disc):
    problem, tracker, samples = around_a_disc
    square = Box([CENTER[0] - RADIUS, CENTER[1] - RADIUS, -np.inf, -np.inf],
                 [CENTER[0] + RADIUS, CENTER[1] + RADIUS, np.inf, np.inf])
    judge = TrackingJudge.for_tracker(tracker, GOAL_TOLERANCE, avoid=(square,))
    result = run_monte_carlo(TrackingClosedLoopFactory(problem.plant, tracker), judge, samples,
                             MonteCarloOptions(workers=2, keep_trajectories=RUNS))
    steps = result.metric("steps_in_avoid")
    for record, count in zip(result.trajectories, steps, strict=True):
        states = record.signals["state"].values
        inside = (np.abs(states[0] - CENTER[0]) <= RADIUS) & (np.abs(states[1]) <= RADIUS)
        assert count == np.count_nonzero(inside)
    np.testing.assert_array_equal(result.success, steps == 0)
    assert 0 < np.count_nonzero(steps) < RUNS


def test_path_constraints_without_a_logged_input_are_an_error_that_says_so(around_a_disc):
    problem, tracker, samples = around_a_disc
    factory = TrackingClosedLoopFactory(problem.plant, tracker, log_input=False)
    judge = TrackingJudge.for_tracker(tracker, GOAL_TOLERANCE, problem.path_constraints)
    result = run_monte_carlo(factory, judge, samples.take(0, 3), MonteCarloOptions())
    assert result.num_errors == 3 and {e.stage for e in result.errors} == {STAGE_JUDGE}
    assert "log_input=True" in result.errors[0].message


def _record(states, inputs) -> RunRecord:
    states, inputs = np.atleast_2d(states), np.atleast_2d(inputs)
    times = np.arange(states.shape[1], dtype=float)
    return RunRecord(0, 0.0, times[-1], states[:, 0], states[:, -1],
                     {"state": LoggedSignal(times, states), "input": LoggedSignal(times, inputs)})


def test_bound_excess_is_the_fraction_of_steps_and_the_largest_overshoot():
    judge = TrackingJudge(np.zeros(1), 1.0, input_lower=[-1.0], input_upper=[2.0])
    verdict = judge(_record(np.zeros((1, 4)), [[0.5, 2.5, -1.75, 2.0]]))
    metrics = dict(zip(judge.metric_names, verdict.metrics, strict=True))
    assert metrics["fraction_over_bound"] == 0.5
    assert metrics["max_bound_excess"] == 0.75
    assert metrics["max_abs_input"] == 2.5
    assert verdict.success  # reported, not failed
    unbounded = TrackingJudge(np.zeros(1), 1.0)
    assert math.isnan(dict(zip(unbounded.metric_names, unbounded(
        _record(np.zeros((1, 2)), [[9.0, 9.0]])).metrics, strict=True))["max_bound_excess"])


def test_a_constraint_that_is_not_vectorized_is_evaluated_step_by_step():
    scalar_only = PathConstraint("scalar_only", lambda x, u: [float(x[0]) - 0.5])
    states = np.array([[1.0, 0.75, 0.25, 1.0]])
    vectorized = PathConstraint("vectorized", lambda x, u: [x[0] - 0.5])
    for constraint in (scalar_only, vectorized):
        judge = TrackingJudge(np.ones(1), 1.0, path_constraints=(constraint,))
        verdict = judge(_record(states, np.zeros((1, 4))))
        assert verdict.metrics[judge.metric_names.index("min_path_margin")] == -0.25
        assert not verdict.success


def test_bad_judge_arguments_raise_typed_errors():
    with pytest.raises(ParameterError, match="TrackingJudge.goal_state"):
        TrackingJudge([np.nan, 0.0], 1e-2)
    with pytest.raises(ParameterError, match="TrackingJudge.tolerance"):
        TrackingJudge(np.zeros(2), np.nan)
    with pytest.raises(ParameterTypeError, match="TrackingJudge.tolerance"):
        TrackingJudge(np.zeros(2), "0.01")
    with pytest.raises(ParameterTypeError, match="path_constraints entry"):
        TrackingJudge(np.zeros(2), 1e-2, path_constraints=(lambda x, u: [x[0]],))
    with pytest.raises(DimensionError, match="avoid has a box of dimension 1"):
        TrackingJudge(np.zeros(2), 1e-2, avoid=(Box([0.0], [1.0]),))
    with pytest.raises(ParameterError, match="both input_lower and input_upper"):
        TrackingJudge(np.zeros(2), 1e-2, input_lower=[-1.0])
    judge = TrackingJudge(np.zeros(2), 1e-2)
    with pytest.raises(ParameterError, match="metric_names are fixed"):
        dataclasses.replace(judge, metric_names=("final_error",))
