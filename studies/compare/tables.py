"""The comparison's tables: runs per disturbance class, worst cases, designs and guarantees,
synthesis diagnostics. Each row function takes the plain results; the table functions add
titles, columns with units, and notes that state the conventions."""

from __future__ import annotations

import numpy as np

from studies.compare.runs import STEPS_PER_SAMPLE
from studies.harness.results import Table, split_table

RUN_PARTS = [
    ("verdicts", ["runs", "in tube at samples", "in tube between samples (dense)", "reach goal",
                  "success (continuous time: dense + goal)",
                  "success (continuous time) where abcd wins x0", "errors"]),
    ("tracking and effort", ["goal time s (median)",
                             "tracking error max (tube half-widths, median)",
                             "tracking error RMS (median)", "effort int |u|^2 dt (median)",
                             "max |u|", "compute per sample ms"]),
]
WORST_PARTS = [
    ("the search", ["abcd wins x0", "evaluations", "badness with w = 0", "worst badness found",
                    "search s"]),
    ("verdicts under the worst case found", ["in tube at samples", "in tube between samples",
                                             "reaches goal"]),
]
DIAGNOSTICS_PARTS = [
    ("the winning set", ["winning cells", "tube cells", "winning fraction", "layers",
                         "x_ref(t0)", "tube at its node spacing"]),
    ("advice", ["binding parameter", "first suggestion", "measured effect"]),
]
"""How the runs, worst-case and diagnostics tables split (each keyed by case and controller,
the first two also by disturbance or initial state)."""


def _rate(values: np.ndarray) -> float:
    values = values[np.isfinite(values)]
    return float(np.mean(values > 0)) if values.size else float("nan")


def _median(values: np.ndarray) -> float:
    values = values[np.isfinite(values)]
    return float(np.median(values)) if values.size else float("nan")


def run_row(case: str, controller: str, kind: str, mc, abcd_wins: np.ndarray,
            compute_ms: float = float("nan")) -> list:
    success = mc.success
    subset = success[abcd_wins]
    return [case, controller, kind, mc.num_runs, _rate(mc.metric("in_tube_samples")),
            _rate(mc.metric("in_tube_dense")), _rate(mc.metric("reached_goal")),
            float(np.mean(success)), float(np.mean(subset)) if subset.size else float("nan"),
            _median(mc.metric("goal_time_s")), _median(mc.metric("tracking_max")),
            _median(mc.metric("tracking_rms")), _median(mc.metric("effort")),
            float(np.nanmax(mc.metric("max_abs_input"))), compute_ms, mc.num_errors]


def runs_table(rows: list, quick: bool) -> list[Table]:
    return split_table(
        "LQR, MPC and ABCD: the same initial states under the same disturbance classes"
        + (" (quick sizes)" if quick else ""),
        ["case", "controller", "disturbance", "runs", "in tube at samples",
         "in tube between samples (dense)", "reach goal",
         "success (continuous time: dense + goal)",
         "success (continuous time) where abcd wins x0", "goal time s (median)",
         "tracking error max (tube half-widths, median)", "tracking error RMS (median)",
         "effort int |u|^2 dt (median)", "max |u|", "compute per sample ms", "errors"], rows,
        ["case", "controller", "disturbance"], RUN_PARTS,
        note="Initial states: x_ref(t0) and uniform draws in the tube's first node box "
             "x_ref(t0) +- delta, the same for every controller. Disturbances |w_i| <= W_i, "
             "piecewise constant over tau, drawn from the same seeds for every controller "
             "('none': W = 0). In tube: every state at s = k tau (samples) or every logged "
             f"integration step, at most tau / {STEPS_PER_SAMPLE} apart (dense), in a tube "
             "cell up to the first goal sample (a reach guarantee ends there). Reach goal: a "
             "sample in a goal cell within the horizon. Success (the Monte-Carlo verdict): "
             "reach goal and in tube between samples (dense), for every controller; abcd "
             "guarantees only 'in tube at samples' and the goal (Controller.guarantee 'sampled'), "
             "abcd_inter also the dense column ('continuous'). Tracking error: max_i |x_i - "
             "x_ref,i(t)| / delta_i over the tube's window (1 = the tube's edge). Effort over "
             "the window. Fractions are of all runs; 'where abcd wins x0' only of the initial "
             "states in the abcd controller's winning set. The MPC runs from the first of the "
             "initial states only (a QP every sample). Compute per sample: the closed loop's "
             "simulation time (plant, controller, loggers) per sampling time tau, in this "
             "process's workers.")


def worst_row(case: str, controller: str, index: int, abcd_wins: bool, worst,
              metrics: dict) -> list:
    return [case, controller, "x_ref(t0)" if index == 0 else f"draw {index}", abcd_wins,
            worst.evaluations, worst.zero_objective, worst.objective,
            bool(metrics["in_tube_samples"] > 0), bool(metrics["in_tube_dense"] > 0),
            bool(metrics["reached_goal"] > 0), worst.seconds]


def worst_table(rows: list, options) -> list[Table]:
    return split_table(
        "Worst-case disturbance searched for each controller",
        ["case", "controller", "initial state", "abcd wins x0", "evaluations",
         "badness with w = 0", "worst badness found", "in tube at samples",
         "in tube between samples", "reaches goal", "search s"], rows,
        ["case", "controller", "initial state"], WORST_PARTS,
        note="Search (diagrams.worst_case): w piecewise constant on segments of whole "
             f"sampling times, each component at a vertex +-W_i; {options.segments} segments "
             f"halved {options.refinements} times, w = 0, every constant vertex and "
             f"{options.random_starts} random vertex sequences, then seeded coordinate ascent "
             f"(flip one component of one segment), at most {options.max_evaluations} "
             "simulations. Badness: the largest depth max_i |x_i - x_ref,i(s)| / delta_i to the "
             "nearest point s of the densely sampled reference, up to the goal (above 1 the "
             "state is outside every box x_ref(s) +- delta); a run that misses the goal scores "
             "1 + its distance to the goal box. The verdict columns use the tube's cells. A "
             "lower bound on the true worst case.")


def design_row(case: str, controller: str, record: dict, guarantee: str, radius: float,
               kind: str) -> list:
    peak = record["peak_rss_mb"]  # None: designed in the study's process (no peak of its own)
    growth = (record["rss_after_mb"] if peak is None else peak) - record["rss_before_mb"]
    return [case, controller, record["design_s"], peak, growth, record["stored_bytes"] / 1024,
            kind, radius, guarantee, record.get("note", "")]


def design_table(rows: list) -> Table:
    return Table(
        "Design cost and guarantee of each controller",
        ["case", "controller", "design s", "peak RSS MB (process)", "RSS growth in design MB",
         "stored kB", "guarantee kind", "radius around x_ref(t0)", "guarantee", "design"],
        rows,
        note="Each ABCD design in a fresh process, each LQR design in the study's process: "
             "design s is the two-stage Riccati solves (LQR) "
             "or abstraction + synthesis (ABCD; the reference and the tube are shared and not "
             "counted); peak RSS (ABCD) includes the interpreter, Drake and the case set-up, "
             "the growth is the part the design added (LQR: resident memory after the design "
             "minus before, no peak of its own). Stored: the saved .npz. Radius (2-norm, "
             "state units): ABCD, the largest ball around x_ref(t0) inside the winning cells "
             "(certified: every point of a winning cell wins; checked by verify_controller); "
             "LQR, the largest radius at which every sampled initial state under vertex "
             "disturbances succeeded (diagrams.region_of_attraction, sampled, not a "
             "certificate). Both are bounded by the tube's half-widths.")


def diagnostics_row(case: str, controller: str, record: dict) -> list:
    d = record["diagnostics"]
    initial = (f"wins, V = {record['initial_value']}" if record["initial_wins"] else "loses")
    tube = "connected" if d["tube_connected"] else (
        f"{d['tube_gaps']} gaps; reference {d['reference_outside']:.1%} outside")
    suggestion = next((s for s in d["suggestions"]), "")
    return [case, controller, record["winning"], record["cells"], d["winning_fraction"],
            d["layers"], initial, tube, d["binding"] or "none", suggestion,
            "; ".join(d["measured"])]


def diagnostics_table(rows: list) -> list[Table]:
    return split_table(
        "Synthesis diagnostics of each abstraction (systems.abcd.diagnostics)",
        ["case", "controller", "winning cells", "tube cells", "winning fraction",
         "layers", "x_ref(t0)", "tube at its node spacing", "binding parameter",
         "first suggestion", "measured effect"], rows, ["case", "controller"],
        DIAGNOSTICS_PARTS,
        note="Binding: the parameter to change first when x_ref(t0) loses or fewer than half "
             "the cells win (none otherwise); advice that does not bind is listed as 'also "
             "consider'. Measured effect: abstraction + reach re-run with the suggested value "
             "(systems.abcd.diagnostics.tuning), when its pairs are few enough to be cheap.")
