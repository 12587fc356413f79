"""Benchmark: sums-of-squares certificates of the LQR (systems.certificates).

``python -m studies.bench.certificates [--quick]`` measures

1. the pendulum's stage-1 certificate (the paper's Q, R, |u| <= 5): median wall time of
   ``REPEATS`` runs against the issue's budget of ``STAGE1_BUDGET_S``;
2. its funnel along the swing-up reference (the default knots): median of
   ``FUNNEL_REPEATS`` runs against ``FUNNEL_BUDGET_S``;
3. (full mode only) one run each of the costlier plants the main job leaves out: the
   3-state system's funnel, the textbook cart-pole's and the acrobot's stage-1 regions
   (the acrobot with at most ``ACROBOT_PROGRAMS`` SDPs).

Quick mode (the main job) runs item 1 only. Every row says whether the certificate holds,
its level and the radius of the largest Euclidean ball inside it. It writes
``results/benchmarks/certificates.json``.
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence

import numpy as np

from studies.harness.cli import study_main
from studies.harness.config import StudyConfig
from studies.harness.metadata import environment_metadata
from studies.harness.results import StudyResult, Table
from systems.certificates import (
    CertificateOptions,
    certify_funnel,
    certify_goal_region,
    certify_stage1_region,
)
from systems.lqr import TwoStageTrackerOptions, design_stage1, design_two_stage_tracker
from systems.plants import Nonlinear3D, Pendulum
from systems.plants.catalog import make_plant
from systems.trajopt.catalog import INPUT_LIMIT, paper_reference

NAME = "bench_certificates"
TITLE = "Benchmark: sums-of-squares certificates of the LQR (stage-1 region, funnel)"

STAGE1_BUDGET_S = 2.0
FUNNEL_BUDGET_S = 60.0
"""The issue's budgets on this machine: the pendulum's stage-1 certificate, its funnel."""
REPEATS, QUICK_REPEATS, FUNNEL_REPEATS = 5, 3, 3
ACROBOT_PROGRAMS = 10
PAPER_R = np.array([[20.0]])


def _timed(function, repeats: int):
    times, value = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        value = function()
        times.append(time.perf_counter() - start)
    return float(np.median(times)), value


def _row(case, repeats, median, budget, certificate, level, radius) -> dict:
    return {"case": case, "runs": repeats, "median_s": median, "budget_s": budget,
            "ratio": median / budget if budget else float("nan"),
            "certified": bool(certificate.certified), "rho": float(level),
            "radius": float(radius)}


def pendulum_records(quick: bool) -> list[dict]:
    """The pendulum's stage-1 region (a stage-1 design alone, no reference) and, in full
    mode, its funnel along the swing-up (the two-stage tracker)."""
    plant = Pendulum(input_limit=INPUT_LIMIT)
    s1 = design_stage1(plant, [np.pi, 0.0], [0.0], np.diag([10.0, 1.0]), PAPER_R)
    bounds = (plant.input_box.lower, plant.input_box.upper)
    repeats = QUICK_REPEATS if quick else REPEATS
    median, goal = _timed(lambda: certify_stage1_region(plant, s1.x_f, s1.u_f, s1.K, s1.S,
                                                        *bounds), repeats)
    rows = [_row("pendulum stage 1 (|u| <= 5)", repeats, median, STAGE1_BUDGET_S, goal, goal.rho,
                 goal.inscribed_radius)]
    if not quick:
        tracker = design_two_stage_tracker(plant, paper_reference("pendulum_swing_up"),
                                           TwoStageTrackerOptions(Q=np.diag([10.0, 1.0]),
                                                                  R=PAPER_R, saturate=True))
        goal = certify_goal_region(plant, tracker)
        median, funnel = _timed(lambda: certify_funnel(plant, tracker, goal), FUNNEL_REPEATS)
        rows.append(_row("pendulum funnel (|u| <= 5)", FUNNEL_REPEATS, median, FUNNEL_BUDGET_S,
                         funnel, funnel.rho[0], funnel.entrance_radius))
    return rows


def other_records() -> list[dict]:
    """One run each: the 3-state funnel, the cart-pole's and acrobot's stage-1 regions."""
    rows = []
    plant = Nonlinear3D(INPUT_LIMIT)
    tracker = design_two_stage_tracker(plant, paper_reference("nonlinear3d_transfer"),
                                       TwoStageTrackerOptions(Q=np.diag([10.0, 1.0, 1.0]),
                                                              R=PAPER_R, saturate=True))
    start = time.perf_counter()
    goal = certify_goal_region(plant, tracker)
    rows.append(_row("3-state stage 1 (|u| <= 5)", 1, time.perf_counter() - start, 0.0, goal,
                     goal.rho, goal.inscribed_radius))
    start = time.perf_counter()
    funnel = certify_funnel(plant, tracker, goal)
    rows.append(_row("3-state funnel (|u| <= 5)", 1, time.perf_counter() - start, 0.0, funnel,
                     funnel.rho[0], funnel.entrance_radius if funnel.certified else 0.0))
    for name, goal_state, Q, R, programs in (
            ("cartpole", [0.0, np.pi, 0.0, 0.0], np.diag([10.0, 10.0, 1.0, 1.0]), [[0.01]], 16),
            ("acrobot_system", [np.pi, 0.0, 0.0, 0.0], np.diag([10.0, 10.0, 1.0, 1.0]), [[1.0]],
             ACROBOT_PROGRAMS)):
        plant = make_plant(name)
        s1 = design_stage1(plant, goal_state, np.zeros(plant.m), Q, np.array(R))
        start = time.perf_counter()
        goal = certify_stage1_region(plant, s1.x_f, s1.u_f, s1.K, s1.S, plant.input_box.lower,
                                     plant.input_box.upper,
                                     CertificateOptions(max_programs=programs))
        rows.append(_row(f"{name} stage 1 (saturated)", 1, time.perf_counter() - start, 0.0,
                         goal, goal.rho, goal.inscribed_radius if goal.certified else 0.0))
    return rows


def run(config: StudyConfig) -> StudyResult:
    config.report("certificates benchmark", 0, 2)
    rows = pendulum_records(config.quick)
    config.report("certificates benchmark", 1, 2)
    if not config.quick:
        rows += other_records()
    config.report("certificates benchmark", 2, 2)
    record = {"rows": rows, "quick": config.quick, "metadata": environment_metadata(config.seed)}
    path = config.study_dir("benchmarks") / "certificates.json"
    path.write_text(json.dumps(record, indent=2))
    result = StudyResult(NAME, TITLE)
    result.summary = (
        "Sums-of-squares certificates of the LQR: the pendulum's stage-1 region and funnel "
        "against the issue's time budgets (median wall time of several runs, ratio to the "
        "budget), and in the full run the costlier plants the main job leaves out. Judged by "
        "the pendulum's certificates holding within their budgets.")
    result.tables.append(Table(
        "Certificate wall times (median of the runs) against the budgets",
        ["case", "runs", "median [s]", "budget [s]", "median / budget", "certified", "rho",
         "ball radius"],
        [[r["case"], r["runs"], r["median_s"], r["budget_s"] or "-",
          r["ratio"] if r["budget_s"] else "-", r["certified"], r["rho"], r["radius"]]
         for r in rows],
        note="ball radius: the largest Euclidean ball in the certified set (the funnel: at "
             "t0); budget '-': no budget, a measurement."))
    for r in rows[:2]:
        result.check(f"{r['case']}: certified", r["certified"])
        if not config.quick:
            result.check(f"{r['case']}: within its budget", r["ratio"] <= 1.0,
                         f"{r['median_s']:.2f} s of {r['budget_s']:.0f} s")
    return result


def main(argv: Sequence[str] | None = None) -> int:
    return study_main(NAME, TITLE, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
