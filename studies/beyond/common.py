"""What the parts of the ``beyond`` study share: sizes, the reference solve, table rows.

The parts (``cart_pole``, ``abstraction``, ``acrobot``,
``quadrotor``) each take the study's config, its :class:`Sizes`, the
output directory and the :class:`~studies.harness.results.StudyResult` they add
tables, figures, checks and notes to. References go into one table (every
plant, method and final-time mode), Monte-Carlo experiments into another.
"""

from __future__ import annotations

import logging
import math
import os
import time
from dataclasses import dataclass

import numpy as np

from diagrams.monte_carlo import MonteCarloOptions, MonteCarloResult
from studies.harness.results import SplitTable, StudyResult
from systems.abcd.catalog import CART_POLE_TUBE_SIZES
from systems.lqr.tracker import TwoStageTracker
from systems.plants import Plant
from systems.trajopt import MultiStartOptions, Reference, TrajectoryProblem, solve_multistart

_log = logging.getLogger("studies.beyond")

SUCCESS_TOLERANCE = 1e-2
"""A tracking run succeeds if |x(end) - x_f|_2 <= this (as in chapter 3)."""

SETTLE_TIME_CONSTANTS = 6.0
"""Runs last t_f + this many slowest stage-1 time constants (rounded up to 0.5 s)."""

MIN_SUCCESS_RATE = 0.99


@dataclass(frozen=True)
class Sizes:
    """Quick (the test suite) or full sizes of every part.

    Attributes
    ----------
    starts : int
        Multi-start guesses of a cold solve (the first is the straight line).
    warm_starts : int
        Guesses of a warm-started solve (the first is the warm start).
    acrobot_starts : int
        Multi-start guesses of the acrobot swing-up (its 4th guess, a pumping rollout,
        lands in the basin of the cheapest optimum found from 6).
    multistart_workers : int
        Processes the starts run on (the result does not depend on it).
    cart_pole_runs, acrobot_runs, quadrotor_runs : int
        Monte-Carlo runs of each tracker.
    roa_samples, roa_steps, roa_start_times : int
        Region-of-attraction estimate: samples per radius, bisection steps, start times.
    abcd_window : float
        Seconds of the end of the cart-pole swing-up that the 4-D tube covers.
    abcd_radius_cells : int
        Tube half-width in cells, every dimension.
    abcd_input_step : float
        Input cell width in N (the input alphabet is the cells' centres).
    verify_samples, abcd_runs, handover_runs : int
        ``verify_controller`` points, disturbed closed-loop runs per disturbance kind,
        stage-1 LQR runs from the goal box.
    """

    starts: int
    warm_starts: int
    acrobot_starts: int
    multistart_workers: int
    cart_pole_runs: int
    acrobot_runs: int
    quadrotor_runs: int
    roa_samples: int
    roa_steps: int
    roa_start_times: int
    abcd_window: float
    abcd_radius_cells: int
    abcd_input_step: float
    verify_samples: int
    abcd_runs: int
    handover_runs: int


def _sizes(quick: bool, **parts) -> Sizes:
    """The cart-pole's reference and tube sizes are the catalog's (the comparison uses them)."""
    tube = CART_POLE_TUBE_SIZES[quick]
    return Sizes(starts=tube.reference_starts, multistart_workers=tube.reference_workers,
                 abcd_window=tube.window, abcd_radius_cells=tube.radius_cells,
                 abcd_input_step=tube.input_step, **parts)


QUICK = _sizes(True, warm_starts=2, acrobot_starts=4, cart_pole_runs=40, acrobot_runs=20,
               quadrotor_runs=10, roa_samples=6, roa_steps=3, roa_start_times=2,
               verify_samples=300, abcd_runs=12, handover_runs=20)
FULL = _sizes(False, warm_starts=3, acrobot_starts=6, cart_pole_runs=200, acrobot_runs=200,
              quadrotor_runs=100, roa_samples=15, roa_steps=6, roa_start_times=5,
              verify_samples=2000, abcd_runs=200, handover_runs=500)
"""The main job's sizes: every part and check of the quick sizes, with more draws; each tracker's
Monte-Carlo batch holds at least 1 / (1 - ``MIN_SUCCESS_RATE``) runs, so the success-rate check
(unchanged) tolerates at least one failed run."""


def sizes(quick: bool) -> Sizes:
    return QUICK if quick else FULL


def monte_carlo_options(keep: int = 0, max_step_size: float = 0.1) -> MonteCarloOptions:
    """Two supervised workers (the machine's cores, at most 2)."""
    return MonteCarloOptions(workers=max(1, min(2, os.cpu_count() or 1)), chunk_size=25,
                             keep_trajectories=keep, max_step_size=max_step_size)


@dataclass(frozen=True)
class SolvedReference:
    """A multi-start solve: the best reference, its start, and the wall time of all starts."""

    label: str
    method: str
    final_time: str
    guess: str
    reference: Reference
    starts: int
    best_start: int
    usable_starts: int
    wall_s: float


def solve_reference(problem: TrajectoryProblem, options, label: str, method: str,
                    starts: int, workers: int, guess: Reference | None = None,
                    guess_name: str = "") -> SolvedReference:
    """``solve_multistart`` with ``starts`` seeded guesses (the first: ``guess`` or the line)."""
    start = time.perf_counter()
    outcome = solve_multistart(problem, options,
                               MultiStartOptions(starts=starts, seed=0, workers=workers), guess)
    wall = time.perf_counter() - start
    usable = sum(1 for record in outcome.starts if record.usable)
    mode = "free" if problem.free_final_time else "fixed"
    first = f"warm: {guess_name}" if guess is not None else "straight line"
    return SolvedReference(label, method, mode, first + (" + seeded" if starts > 1 else ""),
                           outcome.best, starts, outcome.best_index, usable, wall)


REFERENCE_COLUMNS = ["plant", "method", "t_f", "guesses", "starts (usable)", "best start",
                     "quality", "status", "cost", "t_f s", "N", "wall s (all starts)",
                     "best: build + solve s", "replay |x(t_f) - x_g|", "max |u|",
                     "quality detail"]


def reference_row(solved: SolvedReference) -> list:
    r = solved.reference
    return [solved.label, solved.method, solved.final_time, solved.guess,
            f"{solved.starts} ({solved.usable_starts})", solved.best_start, r.quality, r.status,
            r.cost, r.t_f, r.num_segments, solved.wall_s, r.build_s + r.solve_s,
            r.replay_final_error, float(np.max(np.abs(r.inputs))), r.quality_detail]


REFERENCE_PARTS = [
    ("the solve", ["guesses", "starts (usable)", "best start", "quality", "status",
                   "quality detail"]),
    ("the reference", ["cost", "t_f s", "N", "replay |x(t_f) - x_g|", "max |u|"]),
    ("time", ["wall s (all starts)", "best: build + solve s"]),
]
"""The reference table's columns after plant, method and t_f, as three tables."""


def reference_table() -> SplitTable:
    return SplitTable("References by multi-start (every plant, method and final-time mode)",
                      list(REFERENCE_COLUMNS), ["plant", "method", "t_f"], REFERENCE_PARTS,
                      note="Quality: the solver's exit, the open-loop replay (RK5 at 1e-10 under "
                           "u_ref, tolerance 2 % of the knots' state range) and the path "
                           "constraints, worst of the three (README 'Reference quality'). "
                           "'starts (usable)': guesses solved / not failed; the best is the lowest "
                           "cost among the usable ones.")


def check_reference(result: StudyResult, solved: SolvedReference, why_acceptable: str) -> None:
    """A failed reference fails the study; an acceptable one is explained in a note."""
    r = solved.reference
    result.check(f"{solved.label} {solved.method} ({solved.final_time} t_f): reference not "
                 "failed", r.quality in ("solved", "acceptable"),
                 f"{r.quality}: {r.quality_detail}")
    if r.quality == "acceptable":
        result.notes.append(f"{solved.label} {solved.method} ({solved.final_time} t_f) is only "
                            f"'acceptable': {r.quality_detail}. {why_acceptable}")
        _log.warning("%s %s is acceptable: %s", solved.label, solved.method, r.quality_detail)


def settle_time(tracker: TwoStageTracker, plant: Plant) -> float:
    """SETTLE_TIME_CONSTANTS slowest time constants of the stage-1 loop, rounded up to 0.5 s."""
    A, B = plant.jacobians(tracker.x_f, tracker.u_f)
    slowest = float(np.max(np.linalg.eigvals(A - B @ tracker.K_stage1).real))
    return math.ceil(2.0 * SETTLE_TIME_CONSTANTS / -slowest) / 2.0


MC_COLUMNS = ["plant", "experiment", "runs", "region", "success rate", "errors",
              "final error median", "final error max", "max deviation max", "max |u|",
              "runs over the input box", "wall s", "ms/run"]


MC_PARTS = [
    ("success and time", ["runs", "region", "success rate", "errors", "wall s", "ms/run"]),
    ("tracking error and input", ["final error median", "final error max",
                                  "max deviation max", "max |u|", "runs over the input box"]),
]
"""The Monte-Carlo table's columns after plant and experiment, as two tables."""


def monte_carlo_table() -> SplitTable:
    return SplitTable("Closed-loop Monte-Carlo of the trackers", list(MC_COLUMNS),
                      ["plant", "experiment"], MC_PARTS,
                      note=f"success: |x(end) - x_f|_2 <= {SUCCESS_TOLERANCE} and no simulator "
                           "failure (and, where the experiment says so, the track kept); deviation "
                           "|x - x_ref(t)|_2 at integration steps; 'region': the sampling box "
                           "half-widths per state around x_ref(t').")


def monte_carlo_row(plant: str, experiment: str, region: str,
                    outcome: MonteCarloResult) -> list:
    final = outcome.metric("final_error")
    bound = outcome.input_bound_summary()
    over = "-" if bound is None else f"{bound.runs_over_bound}/{bound.runs}"
    return [plant, experiment, outcome.num_runs, region, outcome.success_rate,
            outcome.num_errors, float(np.nanmedian(final)), float(np.nanmax(final)),
            float(np.nanmax(outcome.metric("max_deviation"))),
            float(np.nanmax(outcome.metric("max_abs_input"))), over, outcome.wall_s,
            outcome.ms_per_run]


def converged(outcome: MonteCarloResult) -> str:
    """'k/N' converged runs, for the headline table."""
    return f"{int(np.count_nonzero(outcome.success))}/{outcome.num_runs}"


def half_widths(values) -> str:
    return "(" + ", ".join(f"{v:g}" for v in np.asarray(values, dtype=float)) + ")"
