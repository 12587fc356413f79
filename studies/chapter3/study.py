"""Chapter 3: two-stage LQR tracking of the chapter-2 references, Monte-Carlo evaluation,
and (beyond the paper) a sampled region of attraction along each reference.

For each reference (pendulum swing-up, pendulum moving start, 3-state transfer):

- stage 1 at the goal: S_stage1 beside the paper's eq. (3.4.2) / (3.4.4);
- stage 2 along the reference: K(t) (Figs. 3.2, 3.8);
- 5 and 1000 (pendulum) or 5 and 200 (3-state) closed-loop runs from a box of
  half-width 0.5 / 0.3 around x_ref(t0), as the paper's Appendix A samples
  (Figs. 3.3-3.6, 3.9, 3.10);
- runs from x_ref(t') + box of half-width 0.3 with t' uniform in [t0, t_f]
  (Figs. 3.7, 3.11);
- each of these twice on the same samples: unsaturated, as the paper ran them
  (the table says in how many runs, and by how much, u left |u| <= 5, which
  the plant cannot apply), and saturated at |u| <= 5, the tracker's default;
- the largest ball radius r(t') for which all N samples converge, by
  bisection, without and with saturation |u| <= 5, drawn as a funnel;
- (beyond the paper, its Sec. 5.2) LQG on the swing-up measuring the angle only
  (``studies.chapter3.lqg``): the tracker on the Kalman estimate, beside the raw
  measurement and the exact state, with the filter's consistency checked.

A run succeeds if |x(t_f + T_settle) - x_f|_2 <= SUCCESS_TOLERANCE, with
T_settle = SETTLE_TIME_CONSTANTS slowest stage-1 time constants (rounded up to
0.5 s). The references (``systems.trajopt.catalog.paper_reference``) end at the goal
equilibrium with u_ref(t_f) = u_f = 0, so the law is continuous at t_f:
|K(t_f) - K_inf| is tabulated.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass

import numpy as np

from diagrams.animation import animate_runs, scene_for_plant
from diagrams.closed_loop import TrackingClosedLoopFactory
from diagrams.initial_states import samples_around_reference
from diagrams.monte_carlo import MonteCarloOptions, MonteCarloResult, run_monte_carlo
from diagrams.region_of_attraction import RegionOfAttractionOptions, estimate_radii
from diagrams.tracking_judge import TrackingJudge
from studies.chapter3 import figures
from studies.chapter3.lqg import run_lqg
from studies.harness.animations import record_safely
from studies.harness.cli import study_main
from studies.harness.config import StudyConfig
from studies.harness.results import StudyResult, Table, split_table
from systems.lqr.tracker import TwoStageTracker, TwoStageTrackerOptions, design_two_stage_tracker
from systems.plants import Nonlinear3D, Pendulum, PendulumParameters, Plant
from systems.trajopt.catalog import INPUT_LIMIT, paper_reference

NAME = "chapter3"
TITLE = "Chapter 3: two-stage LQR tracking, Monte-Carlo evaluation, region of attraction"

PAPER_R = np.array([[20.0]])  # eq. (3.4.1), (3.4.3)
PAPER_S22_PRINTED = 230.8806  # eq. (3.4.2) prints S22 = S11, a typo for 10.6640
S_AGREEMENT = 5e-5  # the paper prints 4 decimals
TERMINAL_EXACT = 1e-12  # S(t_f) = S_stage1 is imposed, not integrated
SUCCESS_TOLERANCE = 1e-2
MIN_SUCCESS_RATE = 0.99
SETTLE_TIME_CONSTANTS = 6.0
RANDOM_START_RADIUS = 0.3  # Figs. 3.7, 3.11
SATURATED_ROA_LIMIT = INPUT_LIMIT  # |u| <= 5
MC_TABLE_TITLE = "Monte-Carlo closed-loop runs, unsaturated (the paper) and saturated at |u| <= 5"
MC_COLUMNS = ["problem", "figure", "start", "box half-width", "input", "runs", "success rate",
              "final error median", "final error max", "max deviation median",
              "max deviation max", "max |u|", "runs with |u| > 5", "max |u| - 5", "wall [s]",
              "per run [ms]"]
MC_PARTS = [
    ("success", ["start", "box half-width", "runs", "success rate"]),
    ("tracking error", ["final error median", "final error max", "max deviation median",
                        "max deviation max"]),
    ("input and time", ["max |u|", "runs with |u| > 5", "max |u| - 5", "wall [s]",
                        "per run [ms]"]),
]
"""The Monte-Carlo table's columns (one row per experiment) as three tables, ``MC_TABLE_TITLE``
and the part's name as title."""
INPUT_KINDS = ((False, "unsaturated (paper)"), (True, "|u| <= 5"))


@dataclass(frozen=True)
class Problem:
    """One chapter-3 experiment and the paper's numbers for it."""

    name: str
    label: str
    plant: Plant
    Q: np.ndarray
    paper_S: np.ndarray
    paper_S_equation: str
    radius: float
    counts: tuple[int, int]
    roa_radius_upper: float
    figure_numbers: dict


PROBLEMS = (
    Problem("pendulum_swing_up", "pendulum experiment 1",
            Pendulum(PendulumParameters(), INPUT_LIMIT), np.diag([10.0, 1.0]),
            np.array([[230.8806, 49.2538], [49.2538, 10.6640]]), "3.4.2", 0.5, (5, 1000), 8.0,
            {"gains": "3.2", "few": "3.3", "many": "3.4", "random": "3.7"}),
    Problem("pendulum_moving_start", "pendulum experiment 2",
            Pendulum(PendulumParameters(), INPUT_LIMIT), np.diag([10.0, 1.0]),
            np.array([[230.8806, 49.2538], [49.2538, 10.6640]]), "3.4.2", 0.5, (5, 1000), 8.0,
            {"gains": "(not in paper)", "few": "3.5", "many": "3.6", "random": "(not in paper)"}),
    Problem("nonlinear3d_transfer", "3-state system",
            Nonlinear3D(INPUT_LIMIT), np.diag([10.0, 1.0, 1.0]),
            np.array([[20.3206, 10.1431, 14.4684], [10.1431, 10.4979, 9.7904],
                      [14.4684, 9.7904, 14.6787]]), "3.4.4", 0.3, (5, 200), 3.0,
            {"gains": "3.8", "few": "3.9", "many": "3.10", "random": "3.11"}),
)


@dataclass(frozen=True)
class Sizes:
    counts_scale: int  # 1: the paper's counts; else divide the large count
    random_start_runs: int
    roa: RegionOfAttractionOptions
    roa_start_times: int


def _sizes(quick: bool, settle: float) -> Sizes:
    if quick:
        roa = RegionOfAttractionOptions(samples_per_trial=6, bisection_steps=3, settle_time=settle)
        return Sizes(counts_scale=25, random_start_runs=8, roa=roa, roa_start_times=2)
    roa = RegionOfAttractionOptions(samples_per_trial=50, bisection_steps=7, settle_time=settle)
    return Sizes(counts_scale=1, random_start_runs=100, roa=roa, roa_start_times=6)


def run(config: StudyConfig) -> StudyResult:
    result = StudyResult(NAME, TITLE)
    result.summary = (
        "Two-stage LQR tracking of the chapter-2 references (pendulum, 3-state system): the "
        "stage-1 S at the goal beside the paper's, the stage-2 gains along the reference, "
        "Monte-Carlo closed loops from boxes around the reference (unsaturated as in the paper "
        "and saturated at |u| <= 5) and a sampled region of attraction along it. A run "
        "succeeds if it settles within the success tolerance of the goal.")
    out = config.study_dir(NAME)
    mc = MonteCarloOptions(workers=max(1, min(2, os.cpu_count() or 1)), chunk_size=50)
    s_table = Table("Stage-1 S at the goal beside the paper",
                    ["problem", "entry", "computed", "paper", "|difference|"],
                    [], note=f"Paper eq. (3.4.2) prints S22 = {PAPER_S22_PRINTED} (= S11), a "
                    "typo: the symmetric ARE solution has S22 = 10.6640, used here.",
                    significant={"computed": 7, "paper": 7})
    design_table = Table("Two-stage designs", ["problem", "t_f [s]", "u_ref(t_f)", "u_f",
                         "|K(t_f) - K_inf|", "max |k0|", "stage-2 Riccati [s]", "settle [s]"],
                         [])
    mc_rows = []
    mc_note = (f"success: |x(t_f + settle) - x_f|_2 <= {SUCCESS_TOLERANCE}; deviation "
               "|x - x_ref(t)|_2 and |u| at integration steps; both input kinds run on the same "
               "samples; the unsaturated runs are the paper's, and need inputs the plant "
               "(|u| <= 5) cannot apply where the table says so.")
    roa_table = Table("Region of attraction along the reference (beyond the paper)",
                      ["problem", "t' [s]", "r unsaturated", "r with |u| <= 5", "runs"], [],
                      note="largest ball radius with every sample converging (bisection); "
                      "a sampled estimate, not a certificate; '>= r': no sample failed up to "
                      "the largest radius tried.")
    references = [_study_problem(problem, index, config, mc, out, result,
                                 (s_table, design_table, mc_rows, roa_table))
                  for index, problem in enumerate(PROBLEMS)]
    mc_tables = split_table(MC_TABLE_TITLE, MC_COLUMNS, mc_rows, ["problem", "figure", "input"],
                            MC_PARTS, note=mc_note)
    result.tables += [s_table, design_table, *mc_tables, roa_table]
    swing_up = PROBLEMS[0]
    run_lqg(swing_up.plant, references[0], swing_up.Q, PAPER_R, config, mc, out, result)
    return result


def _study_problem(problem, index, config, mc, out, result, tables):
    """Every experiment of one problem; returns its reference."""
    s_table, design_table, mc_rows, roa_table = tables
    reference = paper_reference(problem.name)
    plant = problem.plant
    tracker = design_two_stage_tracker(  # the paper's law is unsaturated
        plant, reference, TwoStageTrackerOptions(Q=problem.Q, R=PAPER_R, saturate=False))
    tracker.save(out / f"{problem.name}_tracker.npz")
    settle = _settle_time(tracker, plant)
    sizes = _sizes(config.quick, settle)
    _stage1_rows(problem, tracker, s_table, result)
    design_table.rows.append(_design_row(problem, tracker, reference, settle))
    result.check(f"{problem.name}: S(t_f) = S_stage1 (eq. 3.3.11)",
                 np.max(np.abs(tracker.S.value(tracker.t_f) - tracker.S_stage1)) <= TERMINAL_EXACT)
    result.figures.append(figures.gains(tracker, problem, out))
    factory = TrackingClosedLoopFactory(plant=problem.plant, tracker=tracker)
    judge = TrackingJudge.for_tracker(tracker, SUCCESS_TOLERANCE)
    end_time = tracker.t_f + settle
    few, many = problem.counts[0], max(2, problem.counts[1] // sizes.counts_scale)
    experiments = (("few", "t0", problem.radius, few, False),
                   ("many", "t0", problem.radius, many, False),
                   ("random", "t' uniform", RANDOM_START_RADIUS, sizes.random_start_runs, True))
    replays = []  # the first run of the "few" experiment, per input kind
    for stream, (kind, start, radius, count, random_start) in enumerate(experiments):
        rng = config.rng(100 * index + stream)
        samples = samples_around_reference(reference, radius, count, rng, end_time,
                                           region="box", random_start_time=random_start)
        for saturate, input_kind in INPUT_KINDS:
            loop = dataclasses.replace(factory, tracker=tracker.with_saturation(saturate))
            outcome = run_monte_carlo(loop, judge, samples,
                                      dataclasses.replace(mc, keep_trajectories=count),
                                      config.progress, f"{problem.name} {kind} {input_kind}",
                                      executor=config.executor)
            mc_rows.append(_mc_row(problem, kind, start, radius, input_kind, outcome))
            _judge_experiment(problem, kind, start, radius, input_kind, outcome, result)
            if not saturate:
                result.figures.append(figures.trajectories(reference, outcome, problem, kind,
                                                           out))
            if kind == "few":
                replays.append((outcome.trajectories[0], input_kind))
    record_safely(result, lambda: _animation(problem, reference, replays, out))
    _region_of_attraction(problem, index, reference, factory, judge, sizes, config, mc,
                          roa_table, result, out)
    return reference


def _animation(problem, reference, replays, out):
    """Run 0 of the box around x_ref(t0), unsaturated (the paper) beside |u| <= 5."""
    scene = scene_for_plant(problem.plant, reference=reference)
    return animate_runs(scene, [run for run, _ in replays], out / f"animation_{problem.name}.html",
                        f"{problem.label}: the two-stage LQR tracker from one initial state "
                        f"of the box of half-width {problem.radius} around x_ref(t0)",
                        [f"{kind}, final error {_final_error(run, reference):.2g}"
                         for run, kind in replays])


def _final_error(run, reference) -> float:
    return float(np.linalg.norm(run.final_state - reference.x_final))


def _judge_experiment(problem, kind, start, radius, input_kind, outcome, result) -> None:
    """The experiment's check, and for the paper's (unsaturated) runs the headline row."""
    if input_kind == INPUT_KINDS[0][1] and kind != "few" and \
            "not in paper" not in problem.figure_numbers[kind]:
        converged = int(round(outcome.success_rate * outcome.num_runs))
        plotted = problem.counts[1]
        result.compare(f"{problem.label}, Fig. {problem.figure_numbers[kind]}",
                       f"runs converged ({start}, box {radius})",
                       f"{plotted}/{plotted} (plotted)" if kind == "many" else "all (plotted)",
                       f"{converged}/{outcome.num_runs}")
    failures = sum(1 for f in outcome.failures if f)
    result.check(f"{problem.name} {kind}, {input_kind}: success rate >= {MIN_SUCCESS_RATE}",
                 outcome.success_rate >= MIN_SUCCESS_RATE and failures == 0,
                 f"{outcome.success_rate:.3f} of {outcome.num_runs} runs, "
                 f"{failures} simulator failures, {outcome.num_errors} errors")


def _settle_time(tracker: TwoStageTracker, plant: Plant) -> float:
    A, B = plant.jacobians(tracker.x_f, tracker.u_f)
    slowest = np.max(np.linalg.eigvals(A - B @ tracker.K_stage1).real)
    return math.ceil(2.0 * SETTLE_TIME_CONSTANTS / -slowest) / 2.0


def _stage1_rows(problem, tracker, table, result) -> None:
    n = tracker.num_states
    for i in range(n):
        for j in range(i, n):
            ours, paper = tracker.S_stage1[i, j], problem.paper_S[i, j]
            table.rows.append([problem.name, f"S{i + 1}{j + 1}", ours, paper, abs(ours - paper)])
    difference = np.max(np.abs(tracker.S_stage1 - problem.paper_S))
    if problem.name != "pendulum_moving_start":  # same goal and weights as swing-up
        for i, j in ((0, 0), (0, n - 1), (n - 1, n - 1)):
            typo = " (printed 230.8806, a typo)" if problem.paper_S_equation == "3.4.2" and \
                i == j == 1 else ""
            result.compare(f"{problem.label}, eq. {problem.paper_S_equation}",
                           f"S_stage1[{i + 1},{j + 1}]{typo}", float(problem.paper_S[i, j]),
                           float(tracker.S_stage1[i, j]))
    result.check(f"{problem.name}: S_stage1 equals paper eq. ({problem.paper_S_equation})",
                 difference <= S_AGREEMENT, f"max |difference| = {difference:.2e}")
    positive = np.min(np.linalg.eigvalsh(tracker.S_stage1)) > 0
    result.check(f"{problem.name}: S_stage1 > 0 (Corollary 3.2.1.1)", positive)


def _design_row(problem, tracker, reference, settle) -> list:
    times = np.linspace(tracker.t0, tracker.t_f, 400)
    k0 = max(float(np.max(np.abs(tracker.k0.value(t)))) for t in times)
    jump = float(np.max(np.abs(tracker.K.value(tracker.t_f) - tracker.K_stage1)))
    return [problem.name, tracker.t_f, float(reference.u_final[0]), float(tracker.u_f[0]), jump,
            k0, tracker.stage2_solve_s, settle]


def _mc_row(problem, kind, start, radius, input_kind, outcome: MonteCarloResult) -> list:
    final, deviation = outcome.metric("final_error"), outcome.metric("max_deviation")
    bound = outcome.input_bound_summary()
    return [problem.name, problem.figure_numbers[kind], start, radius, input_kind,
            outcome.num_runs, outcome.success_rate, float(np.median(final)), float(np.max(final)),
            float(np.median(deviation)), float(np.max(deviation)),
            float(np.max(outcome.metric("max_abs_input"))),
            f"{bound.runs_over_bound}/{bound.runs}", bound.max_excess, outcome.wall_s,
            outcome.ms_per_run]


def _region_of_attraction(problem, index, reference, factory, judge, sizes, config, mc,
                          table, result, out) -> None:
    starts = np.linspace(reference.t0, reference.t_f, sizes.roa_start_times + 1)[:-1]
    options = RegionOfAttractionOptions(
        samples_per_trial=sizes.roa.samples_per_trial, radius_upper=problem.roa_radius_upper,
        bisection_steps=sizes.roa.bisection_steps, region="ball",
        settle_time=sizes.roa.settle_time)
    estimates = {}
    for saturate in (False, True):
        loop = TrackingClosedLoopFactory(plant=problem.plant,
                                         tracker=factory.tracker.with_saturation(saturate))
        label = f"{problem.name} ROA {'|u|<=5' if saturate else 'unsaturated'}"
        estimates[saturate] = estimate_radii(loop, judge, reference, starts,
                                             config.rng(100 * index + 10 + int(saturate)),
                                             options, mc, config.progress, label,
                                             executor=config.executor)
    runs_per_start = (estimates[False].runs + estimates[True].runs) // starts.size
    for k, t in enumerate(starts):
        table.rows.append([problem.name, float(t), _radius_cell(estimates[False], k),
                           _radius_cell(estimates[True], k), runs_per_start])
    result.figures.append(figures.funnel(reference, estimates, problem, out))
    # The paper's box of half-width r has corners at distance r sqrt(n).
    needed = problem.radius * np.sqrt(reference.num_states)
    for saturate, name in ((False, "unsaturated"), (True, "|u| <= 5")):
        at_start = estimates[saturate].radii[0]
        result.check(f"{problem.name}: estimated region at t0 ({name}) contains the paper's "
                     f"sampling box", at_start >= needed,
                     f"r(t0) = {at_start:.3f} >= {problem.radius} sqrt({reference.num_states})"
                     f" = {needed:.3f}")


def _radius_cell(estimate, k: int):
    """The radius, or ">= r" when no sample failed up to the largest radius tried."""
    radius = float(estimate.radii[k])
    return f">= {radius:g}" if np.isinf(estimate.rejected[k]) else radius


def main(argv=None) -> int:
    return study_main(NAME, TITLE, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
