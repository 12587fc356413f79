"""The verdict of one tracking run: convergence, and the constraints the plant and problem impose.

A run converging to the goal is not a success if it crossed an obstacle or
needed inputs the plant cannot apply. :class:`TrackingJudge` checks, at every
logged integration step of the simulated trajectory (not only at the
reference's knots, where trajectory optimization imposed them):

- the path constraints h(x, u) >= 0 of the trajectory problem (eq. 2.1.3d,
  e.g. ``circular_obstacle``), evaluated on the logged x and u;
- the avoid boxes (a run touching one fails);
- the plant's input box: it reports how often and by how much u left it
  (with the tracker's default saturation it never does).

Between logged steps nothing is checked: a step can cut the corner of a
disc. The steps are the integrator's (``MonteCarloOptions.max_step_size``
bounds them).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from diagrams.monte_carlo.records import (
    INPUT_SIGNAL,
    STATE_SIGNAL,
    TRACKING_ERROR_SIGNAL,
    RunRecord,
    Verdict,
)
from systems.box import Box
from systems.errors import DimensionError, ParameterError
from systems.lqr.piecewise import held_after
from systems.lqr.tracker import TwoStageTracker
from systems.trajopt.problem import PathConstraint
from systems.validation import finite_array, instance_of, positive_real

TRACKING_METRICS = ("final_error", "max_deviation", "max_abs_input", "fraction_over_bound",
                    "max_bound_excess", "min_path_margin", "steps_in_avoid")


@dataclass(frozen=True, eq=False)
class TrackingJudge:
    """Chapter-3 evaluation of one run, plus the problem's constraints (module docstring).

    Metrics (NaN where the signal they need is not logged, or nothing is checked):

    - ``final_error`` = |x(T) - x_f|_2 at the run's end time T;
    - ``max_deviation`` = max over steps of |x - x_ref(t)|_2 (x_ref held at
      x_f from t_f on), from the logged tracking error or else from the
      logged states and ``x_ref``;
    - ``max_abs_input`` = max over steps of |u|_inf;
    - ``fraction_over_bound`` = fraction of steps with u outside
      [input_lower, input_upper]; ``max_bound_excess`` = max over steps and
      components of max(u - u_upper, u_lower - u, 0);
    - ``min_path_margin`` = min over steps and components of every path
      constraint's h(x, u) (< 0: violated);
    - ``steps_in_avoid`` = steps with x in an avoid box.

    Success: the run finished, final_error <= ``tolerance``, every path
    constraint held at every step (the input must be logged) and no step was
    in an avoid box. Leaving the input box is reported, not failed.
    """

    goal_state: np.ndarray
    tolerance: float
    x_ref: PiecewisePolynomial | None = None
    input_lower: np.ndarray | None = None
    input_upper: np.ndarray | None = None
    path_constraints: tuple[PathConstraint, ...] = ()
    avoid: tuple[Box, ...] = ()
    metric_names: tuple[str, ...] = TRACKING_METRICS

    def __post_init__(self):
        set_ = object.__setattr__
        goal = finite_array(self.goal_state, "TrackingJudge.goal_state", (None,))
        set_(self, "goal_state", goal)
        set_(self, "tolerance", positive_real(self.tolerance, "TrackingJudge.tolerance"))
        if self.x_ref is not None:
            instance_of(self.x_ref, "TrackingJudge.x_ref", PiecewisePolynomial)
        if (self.input_lower is None) != (self.input_upper is None):
            raise ParameterError("TrackingJudge: give both input_lower and input_upper, or "
                                 "neither")
        if self.input_lower is not None:
            box = Box(self.input_lower, self.input_upper)  # refuses NaN and lower > upper
            set_(self, "input_lower", box.lower)
            set_(self, "input_upper", box.upper)
        set_(self, "path_constraints", tuple(self.path_constraints))
        for c in self.path_constraints:
            instance_of(c, "TrackingJudge.path_constraints entry", PathConstraint)
        set_(self, "avoid", tuple(self.avoid))
        for box in self.avoid:
            instance_of(box, "TrackingJudge.avoid entry", Box)
            if box.dim != goal.size:
                raise DimensionError(f"TrackingJudge.avoid has a box of dimension {box.dim}; "
                                     f"the state has {goal.size} components")
        if tuple(self.metric_names) != TRACKING_METRICS:
            raise ParameterError(f"TrackingJudge.metric_names are fixed: {TRACKING_METRICS}")

    @classmethod
    def for_tracker(cls, tracker: TwoStageTracker, tolerance: float,
                    path_constraints=(), avoid=()) -> TrackingJudge:
        """Judge runs against the tracker's goal, reference (held at x_f after t_f) and the
        plant's input box it records; optionally the problem's path constraints and avoid sets."""
        instance_of(tracker, "TrackingJudge.for_tracker tracker", TwoStageTracker)
        return cls(goal_state=tracker.x_f, tolerance=tolerance,
                   x_ref=held_after(tracker.x_ref, tracker.x_f),
                   input_lower=tracker.input_lower, input_upper=tracker.input_upper,
                   path_constraints=tuple(path_constraints), avoid=tuple(avoid))

    def __call__(self, record: RunRecord) -> Verdict:
        final_error = float(np.linalg.norm(record.final_state - self.goal_state))
        if not np.isfinite(final_error):
            final_error = float("inf")
        states = record.signals.get(STATE_SIGNAL)
        inputs = record.signals.get(INPUT_SIGNAL)
        deviation = self._deviation(record.signals, states)
        max_input = _max_column_norm(record.signals, INPUT_SIGNAL, np.inf)
        fraction, excess = self._bound_excess(inputs)
        margin = self._path_margin(states, inputs)
        in_avoid = self._steps_in_avoid(states)
        success = (not record.failure and final_error <= self.tolerance
                   and (not self.path_constraints or margin >= 0.0)
                   and (not self.avoid or in_avoid == 0))
        return Verdict(success=bool(success), metrics=(final_error, deviation, max_input,
                                                       fraction, excess, margin, in_avoid))

    def _deviation(self, signals: Mapping, states) -> float:
        deviation = _max_column_norm(signals, TRACKING_ERROR_SIGNAL, 2)
        if np.isnan(deviation) and self.x_ref is not None and states is not None \
                and states.times.size:
            gap = states.values - self.x_ref.vector_values(states.times)
            deviation = float(np.max(np.linalg.norm(gap, axis=0)))
        return deviation

    def _bound_excess(self, inputs) -> tuple[float, float]:
        if self.input_lower is None or inputs is None or inputs.values.shape[1] == 0:
            return float("nan"), float("nan")
        u = inputs.values
        over = np.maximum(u - self.input_upper[:, None], self.input_lower[:, None] - u)
        per_step = np.max(np.maximum(over, 0.0), axis=0)
        return float(np.mean(per_step > 0.0)), float(np.max(per_step))

    def _path_margin(self, states, inputs) -> float:
        if not self.path_constraints or states is None or states.times.size == 0:
            return float("nan")
        if inputs is None or inputs.values.shape[1] != states.values.shape[1]:
            raise ParameterError("TrackingJudge: path constraints h(x, u) need the input u "
                                 "logged at every step; build the closed loop with "
                                 "log_input=True")
        return min(_constraint_minimum(c, states.values, inputs.values)
                   for c in self.path_constraints)

    def _steps_in_avoid(self, states) -> float:
        if not self.avoid or states is None:
            return float("nan")
        points = states.values.T
        inside = np.zeros(points.shape[0], dtype=bool)
        for box in self.avoid:
            inside |= box.contains(points)
        return float(np.count_nonzero(inside))


def _constraint_minimum(constraint: PathConstraint, X: np.ndarray, U: np.ndarray) -> float:
    """min over steps and components of h(x, u): vectorized over the steps when h allows."""
    steps = X.shape[1]
    try:
        values = np.array([np.broadcast_to(np.asarray(v, dtype=float), (steps,))
                           for v in constraint.function(X, U)])
        vectorized = values.shape == (constraint.size, steps)
    except (TypeError, ValueError, IndexError):
        vectorized = False
    if not vectorized:
        values = np.column_stack([constraint.evaluate(X[:, k], U[:, k]) for k in range(steps)])
    return float(np.min(values)) if not np.isnan(values).any() else float("nan")


def _max_column_norm(signals: Mapping, name: str, order) -> float:
    if name not in signals or signals[name].values.shape[1] == 0:
        return float("nan")
    return float(np.max(np.linalg.norm(signals[name].values, ord=order, axis=0)))
