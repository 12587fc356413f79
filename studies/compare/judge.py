"""One judge for every controller of the comparison: the tube, the goal, tracking and effort.

Both controllers run on the same clock: run time s = t - start, with s = 0 at
the tube's first node x_ref(t_start) (the tracker is designed on reference time
and shifted by -t_start; the lookup controller is time-invariant). Over a run
of horizon T:

- the *samples* are the states at s = k tau (interpolated linearly between
  logged steps; every diagram of the study has events at k tau, so they are
  logged exactly), the *steps* every logged integration state (the dense check;
  ``MonteCarloOptions.max_step_size`` bounds their spacing);
- ``reached_goal``: some sample in a goal cell; ``goal_time_s`` the first;
- ``in_tube_samples`` / ``in_tube_dense``: every sample / step up to the first
  goal sample (the whole run if the goal is never reached) in a tube cell --
  a reach guarantee says nothing after the goal;
- ``tube_depth`` (``measure(depth=True)``, for the search, not a metric): max over those
  steps of min_j max_i |x_i - x_ref,i(s_j)| / delta_i
  over the densely sampled reference s_j (1 on the boundary of the boxes
  x_ref(s_j) +- delta, which the tube's node boxes approximate); the
  worst-case search maximizes it, the verdicts use the tube's cells;
- tracking error max_i |x_i - x_ref,i(s)| / delta_i over s in [0, window]
  (in tube half-widths): its maximum and its time-RMS;
- ``effort``: the integral of |u|_2^2 over [0, window] (trapezoid on the steps).

Success: the run finished, reached the goal and stayed in the tube at every step.
An MPC run is judged alike, with its solve log beside (:class:`SolvingTubeJudge`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from diagrams.abcd_loop import CellRegion
from diagrams.monte_carlo.records import INPUT_SIGNAL, STATE_SIGNAL, RunRecord, Verdict
from diagrams.mpc_loop import solve_log_summary
from systems.errors import DimensionError
from systems.validation import finite_array, instance_of, positive_real

TUBE_METRICS = ("in_tube_samples", "in_tube_dense", "reached_goal", "goal_time_s",
                "tracking_max", "tracking_rms", "effort", "max_abs_input", "steps_checked")

DEPTH_CHUNK = 128
"""States compared with every reference sample at once (bounds the temporaries)."""

SAMPLE_TOLERANCE = 1e-9
"""A step within this of k tau counts as the sample k (in seconds)."""


@dataclass(frozen=True, eq=False)
class TubeJudge:
    """The comparison's verdict of one run (module docstring); picklable plain data.

    Attributes
    ----------
    tau : float
        Sampling time of the samples.
    domain, goal : CellRegion
        Tube cells and goal cells.
    reference_times : ndarray (K,)
        Run times s of ``reference_states`` (s = 0 at the tube's first node).
    reference_states : ndarray (K, n)
        x_ref at those times, dense enough for linear interpolation.
    delta : ndarray (n,)
        The tube's half-widths, > 0.
    goal_center, goal_half_width : ndarray (n,)
        The goal box, for the distance a run stays from it.
    window : float
        Length of the reference's part that the tube covers.
    """

    tau: float
    domain: CellRegion
    goal: CellRegion
    reference_times: np.ndarray
    reference_states: np.ndarray
    delta: np.ndarray
    goal_center: np.ndarray
    goal_half_width: np.ndarray
    window: float
    metric_names: tuple[str, ...] = TUBE_METRICS

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "tau", positive_real(self.tau, "TubeJudge.tau"))
        set_(self, "window", positive_real(self.window, "TubeJudge.window"))
        instance_of(self.domain, "TubeJudge.domain", CellRegion)
        instance_of(self.goal, "TubeJudge.goal", CellRegion)
        times = finite_array(self.reference_times, "TubeJudge.reference_times", (None,))
        n = self.domain.grid.dim
        set_(self, "reference_times", times)
        set_(self, "reference_states", finite_array(
            self.reference_states, "TubeJudge.reference_states", (times.size, n)))
        for name in ("delta", "goal_center", "goal_half_width"):
            set_(self, name, finite_array(getattr(self, name), f"TubeJudge.{name}", (n,)))
        if np.any(self.delta <= 0) or np.any(self.goal_half_width <= 0):
            raise DimensionError("TubeJudge: delta and goal_half_width must be > 0 in every "
                                 "dimension")

    def __call__(self, record: RunRecord) -> Verdict:
        m = self.measure(record)
        success = (not record.failure) and m["reached_goal"] > 0 and m["in_tube_dense"] > 0
        return Verdict(bool(success), tuple(float(m[name]) for name in self.metric_names))

    def badness(self, record: RunRecord) -> float:
        """The worst-case search's objective: above 1 means the run failed.

        The tube depth up to the goal; a run that never reaches the goal scores
        at least 1 + how far (in goal half-widths, beyond the goal box) its
        closest sample stayed.
        """
        m = self.measure(record, depth=True)
        if m["reached_goal"] > 0:
            return float(m["tube_depth"])
        return float(max(m["tube_depth"], 1.0 + m["goal_distance"]))

    def measure(self, record: RunRecord, depth: bool = False) -> dict[str, float]:
        """The metrics of one run, ``goal_distance`` and, with ``depth``, ``tube_depth``
        (the costly one: every step against every reference sample)."""
        states = record.signals[STATE_SIGNAL]
        s, x = states.times - record.start_time, states.values.T
        if s.size == 0:
            return dict.fromkeys(self.metric_names, np.nan) | {"goal_distance": np.inf,
                                                                 "tube_depth": np.inf}
        k = np.arange(int(np.floor(s[-1] / self.tau + SAMPLE_TOLERANCE)) + 1)
        xs = np.column_stack([np.interp(k * self.tau, s, x[:, i]) for i in range(x.shape[1])])
        in_goal = self.goal.contains(xs)
        hits = np.flatnonzero(in_goal)
        reached = hits.size > 0
        last = hits[0] if reached else k[-1]
        steps = s <= last * self.tau + SAMPLE_TOLERANCE
        dense = x[steps]
        distance = np.min(np.max(np.abs(xs - self.goal_center) / self.goal_half_width, axis=1))
        max_error, rms_error = self._tracking(s, x)
        return {
            "in_tube_samples": float(np.all(self.domain.contains(xs[: last + 1]))),
            "in_tube_dense": float(np.all(self.domain.contains(dense))),
            "reached_goal": float(reached),
            "goal_time_s": float(hits[0] * self.tau) if reached else np.nan,
            "tube_depth": self._depth(dense) if depth else np.nan,
            "tracking_max": max_error, "tracking_rms": rms_error,
            "effort": self._effort(record),
            "max_abs_input": _max_abs(record),
            "steps_checked": float(np.count_nonzero(steps)),
            "goal_distance": float(max(distance - 1.0, 0.0)),
        }

    def _depth(self, states: np.ndarray) -> float:
        """max over states of the distance, in half-widths, to the nearest reference box."""
        depth = 0.0
        for first in range(0, states.shape[0], DEPTH_CHUNK):
            part = states[first:first + DEPTH_CHUNK]
            gap = np.abs(part[:, None, :] - self.reference_states[None, :, :]) / self.delta
            depth = max(depth, float(np.max(np.min(np.max(gap, axis=2), axis=1))))
        return depth

    def _tracking(self, s: np.ndarray, x: np.ndarray) -> tuple[float, float]:
        inside = s <= self.window + SAMPLE_TOLERANCE
        if np.count_nonzero(inside) < 2:
            return np.nan, np.nan
        t, xs = s[inside], x[inside]
        ref = np.column_stack([np.interp(t, self.reference_times, self.reference_states[:, i])
                               for i in range(xs.shape[1])])
        error = np.max(np.abs(xs - ref) / self.delta, axis=1)
        span = t[-1] - t[0]
        rms = np.sqrt(np.trapezoid(error**2, t) / span) if span > 0 else float(error[0])
        return float(error.max()), float(rms)

    def _effort(self, record: RunRecord) -> float:
        inputs = record.signals.get(INPUT_SIGNAL)
        if inputs is None or inputs.times.size < 2:
            return np.nan
        t = inputs.times - record.start_time
        inside = t <= self.window + SAMPLE_TOLERANCE
        u2 = np.sum(inputs.values[:, inside] ** 2, axis=0)
        return float(np.trapezoid(u2, t[inside])) if np.count_nonzero(inside) > 1 else np.nan


def _max_abs(record: RunRecord) -> float:
    inputs = record.signals.get(INPUT_SIGNAL)
    if inputs is None or inputs.values.size == 0:
        return np.nan
    return float(np.max(np.abs(inputs.values)))


SOLVE_METRICS = ("failed_solves", "solve_median_s")


@dataclass(frozen=True, eq=False)
class SolvingTubeJudge:
    """:class:`TubeJudge`'s verdict of an MPC run plus its solve log (``solve_log_summary``):
    ``failed_solves`` (each replaced by the two-stage law) and ``solve_median_s``."""

    tube: TubeJudge
    metric_names: tuple[str, ...] = ()

    def __post_init__(self):
        instance_of(self.tube, "SolvingTubeJudge.tube", TubeJudge)
        object.__setattr__(self, "metric_names", tuple(self.tube.metric_names) + SOLVE_METRICS)

    def __call__(self, record: RunRecord) -> Verdict:
        verdict = self.tube(record)
        log = solve_log_summary(record)
        return Verdict(verdict.success, tuple(verdict.metrics) + (log["failures"],
                                                                  log["solve_median_s"]))

    def badness(self, record: RunRecord) -> float:
        return self.tube.badness(record)

    def measure(self, record: RunRecord, depth: bool = False) -> dict[str, float]:
        return self.tube.measure(record, depth)
