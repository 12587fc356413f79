"""Benchmark: the MPC tracker's solve per sample, against the issue's budgets, and its fallbacks.

``python -m studies.bench.mpc [--quick]`` runs the MPC tracker (``systems.mpc``) in
closed loop on

- the paper's pendulum swing-up (|u| <= 5, one collocation solve ending at u = 0;
  Q = diag(10, 1), R = 20), H = 20,
  dt = 0.02 s; budget: median solve per sample <= 2 ms (issue 22);
- the swing-up of Drake's ``cart_pole.sdf`` (|F| <= 80 N, the beyond study's weights,
  its reference's state box and the track |p| <= 1.5 m as a soft path constraint),
  H = 30, dt = 0.02 s; budget <= 5 ms;

from initial states drawn around x_ref(0), over [0, t_f + 1 s], each with both
solvers: Clarabel, the default (Drake 1.58's ClarabelSolver ignores an initial guess), and
OSQP with and without the warm start (the previous solution shifted by one sample; Drake
passes OSQP the primal start only), the ratio of their median solves in a second table;
quick mode: one run per plant over [0, 1 s], Clarabel, and OSQP warm and cold on the
pendulum only. Per run it reads the controller's solve log (every sample's wall time,
failures, slack); the table gives the median over runs of the per-run median solve,
the largest, the ratio of the median to the budget, the failed solves (each replaced
by the two-stage law) and, measured in the same run, the wall time of a closed-loop
run of the MPC against the saturated two-stage tracker's. It writes
``results/benchmarks/mpc.json``. The budget is reported, not checked (a shared,
loaded machine); checked: every logged input inside the box, every run reaches the goal
(full size).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from diagrams.closed_loop import TrackingClosedLoopFactory
from diagrams.initial_states import samples_around_reference
from diagrams.monte_carlo import MonteCarloOptions, run_monte_carlo
from diagrams.mpc_loop import MpcClosedLoopFactory, solve_log_summary
from diagrams.tracking_judge import TrackingJudge
from studies.harness.cli import study_main
from studies.harness.config import StudyConfig
from studies.harness.metadata import environment_metadata
from studies.harness.results import StudyResult, Table
from systems.executors import InProcessExecutor
from systems.lqr import TwoStageTrackerOptions, design_two_stage_tracker
from systems.mpc import MpcOptions, design_mpc
from systems.plants import Pendulum
from systems.plants.cart_pole import cart_pole_sdf
from systems.trajopt import CollocationOptions, solve_trajectory
from systems.trajopt.catalog import (
    CART_POLE_SDF_FORCE_LIMIT,
    CART_POLE_SDF_TRACKER_WEIGHTS,
    INPUT_LIMIT,
    cart_pole_sdf_reference,
    cart_pole_sdf_swing_up,
    cart_pole_track_constraint,
    pendulum_swing_up,
)

NAME = "bench_mpc"
TITLE = "Benchmark: MPC tracking, solve time per sample and fallbacks"

RUNS = {True: 1, False: 6}
"""Closed-loop runs per plant and solver (quick, full)."""
QUICK_END_S = 1.0
"""Quick mode: each run ends here (50 samples), with Clarabel only."""
SETTLE_S = 1.0
SAMPLE_PERIOD = 0.02
GOAL_TOLERANCE = 0.05
SOLVES = (("clarabel", True), ("osqp", True), ("osqp", False))
"""(solver, warm start) of each row; quick mode runs OSQP on the first plant only."""
WARM_START_PAYS = 1.5
"""The cold / warm ratio of the median solve above which the warm start is worth its code
(the project's rule for a faster path)."""
REFERENCE_STARTS = 2
"""Multi-starts of the cart-pole swing-up (the first, the straight line, is infeasible)."""


@dataclass(frozen=True)
class Case:
    """One plant: its closed-loop pieces and the budget of its median solve."""

    name: str
    plant: object
    reference: object
    tracker: object
    options: MpcOptions
    radius: np.ndarray
    budget_s: float


def cases() -> list[Case]:
    """The pendulum (H = 20, budget 2 ms) and the cart-pole (H = 30, budget 5 ms)."""
    pendulum = Pendulum(input_limit=INPUT_LIMIT)
    reference = solve_trajectory(dataclasses.replace(pendulum_swing_up(), final_input=np.zeros(
        1)), CollocationOptions())
    tracker = design_two_stage_tracker(pendulum, reference, TwoStageTrackerOptions(
        Q=np.diag([10.0, 1.0]), R=np.array([[20.0]])))
    cart = cart_pole_sdf(CART_POLE_SDF_FORCE_LIMIT)
    swing_up = cart_pole_sdf_reference(cart, REFERENCE_STARTS, 1).best
    Q, R = CART_POLE_SDF_TRACKER_WEIGHTS
    cart_tracker = design_two_stage_tracker(cart, swing_up, TwoStageTrackerOptions(Q=Q, R=R))
    cart_options = MpcOptions.for_problem(cart_pole_sdf_swing_up(cart, False), SAMPLE_PERIOD,
                                          30, path_constraints=(cart_pole_track_constraint(),))
    return [Case("pendulum", pendulum, reference, tracker, MpcOptions(SAMPLE_PERIOD, 20),
                 np.array([0.2, 0.2]), 2e-3),
            Case("cart_pole_sdf", cart, swing_up, cart_tracker, cart_options,
                 np.array([0.05, 0.1, 0.1, 0.1]), 5e-3)]


def measure(case: Case, solver: str, runs: int, rng: np.random.Generator,
            end_s: float | None = None, warm_start: bool = True) -> dict:
    """MPC and two-stage closed loops from the same ``runs`` initial states, in this process,
    over [0, ``end_s``] (default t_f + SETTLE_S); ``warm_start`` as ``MpcOptions``'s."""
    options = MpcOptions(**{**_fields(case.options), "solver": solver,
                            "warm_start": warm_start})
    design = design_mpc(case.plant, case.tracker, options)
    end = case.reference.t_f + SETTLE_S if end_s is None else end_s
    samples = samples_around_reference(case.reference, case.radius, runs, rng,
                                       end_time=end, region="box")
    judge = TrackingJudge.for_tracker(case.tracker, GOAL_TOLERANCE,
                                      path_constraints=case.options.path_constraints)
    simulation = MonteCarloOptions(workers=1, keep_trajectories=runs)
    results = {}
    for label, factory in (("mpc", MpcClosedLoopFactory(case.plant, design)),
                           ("two_stage", TrackingClosedLoopFactory(case.plant, case.tracker))):
        results[label] = run_monte_carlo(factory, judge, samples, simulation,
                                         executor=InProcessExecutor())
    walls = {label: r.simulation_s / runs for label, r in results.items()}
    mpc = results["mpc"]
    logs = [solve_log_summary(record) for record in mpc.trajectories]
    medians = [log["solve_median_s"] for log in logs]
    median = float(np.median(medians))
    return {
        "plant": case.name, "horizon": options.horizon, "sample_period": options.sample_period,
        "solver": solver, "warm_start": options.warm_start and solver == "osqp",
        "runs": runs, "solve_median_s": median,
        "iterations_median": float(np.median([log["iterations_median"] for log in logs])),
        "solve_median_s_per_run": medians,
        "solve_max_s": float(max(log["solve_max_s"] for log in logs)),
        "solve_cpu_median_s": float(np.median([log["solve_cpu_median_s"] for log in logs])),
        "end_s": end,
        "budget_s": case.budget_s, "ratio_to_budget": median / case.budget_s,
        "within_budget": bool(median <= case.budget_s),
        "samples": int(sum(log["steps"] for log in logs)),
        "failures": int(sum(log["failures"] for log in logs)),
        "box_slack_max": float(max(log["box_slack_max"] for log in logs)),
        "path_slack_max": float(max(log["path_slack_max"] for log in logs)),
        "success_rate": mpc.success_rate, "goal_checked": end_s is None,
        "two_stage_success_rate": results["two_stage"].success_rate,
        "inputs_in_box": bool(np.all(mpc.metric("fraction_over_bound") == 0.0)),
        "mpc_wall_per_run_s": walls["mpc"], "two_stage_wall_per_run_s": walls["two_stage"],
    }


def _fields(options: MpcOptions) -> dict:
    names = ("sample_period", "horizon", "state_box", "path_constraints",
             "slack_linear_weight", "slack_quadratic_weight", "solver", "warm_start",
             "tolerance", "max_iterations")
    return {name: getattr(options, name) for name in names}


def run(config: StudyConfig) -> StudyResult:
    runs = RUNS[config.quick]
    records = []
    end = QUICK_END_S if config.quick else None
    plan = [(index, case, solver, warm) for index, case in enumerate(cases())
            for solver, warm in SOLVES
            if not (config.quick and solver == "osqp" and index > 0)]
    for index, case, solver, warm in plan:  # one rng stream per plant: the same states
        records.append(measure(case, solver, runs, config.rng(10 * index), end, warm))
        config.report("mpc benchmark", len(records), len(plan))
    record = {"records": records, "quick": config.quick,
              "metadata": environment_metadata(config.seed)}
    path = Path(config.out_dir) / "benchmarks" / "mpc.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record, indent=2))
    return _result(records, path, runs)


def _result(records: list[dict], path: Path, runs: int) -> StudyResult:
    result = StudyResult(NAME, TITLE)
    result.summary = (
        "The MPC tracker's cost per sample: a QP over the horizon on the linearization along "
        "the reference, input box hard, state box and path constraints soft, solved every "
        "sample in closed loop on the pendulum (H = 20) and the cart-pole of cart_pole.sdf "
        "(H = 30); the median solve against the issue's budgets, the failed solves (each "
        "replaced by the two-stage law), and a closed-loop run against the two-stage tracker's.")
    rows = [[r["plant"], r["horizon"], _solver_label(r), 1e3 * r["solve_median_s"],
             1e3 * r["solve_cpu_median_s"], 1e3 * r["solve_max_s"], 1e3 * r["budget_s"],
             r["ratio_to_budget"], r["failures"],
             r["mpc_wall_per_run_s"] / r["two_stage_wall_per_run_s"]]
            for r in records]
    span = f"[0, {QUICK_END_S:g} s]" if records and not records[0]["goal_checked"] else \
        f"[0, t_f + {SETTLE_S:g} s]"
    result.tables.append(Table(
        f"Solve per sample (dt = {SAMPLE_PERIOD} s), {runs} closed-loop run(s) per row over "
        f"{span}",
        ["plant", "H", "solver", "median solve [ms]", "median CPU [ms]", "max solve [ms]",
         "budget [ms]", "median / budget", "failed solves", "MPC run / two-stage run"], rows,
        note="median: over runs of each run's median over its samples (the update of the "
        "program and the solve; wall time, and this process's CPU time, which other "
        "processes on the shared cores disturb less); failed solves fall back to the "
        "two-stage law and are counted; the last column is the simulation time of a "
        "closed-loop MPC run over that of the saturated two-stage tracker from the same "
        "initial state, measured in the same run."))
    warm = _warm_start_table(records)
    if warm is not None:
        result.tables.append(warm)
    for r in records:
        label = f"{r['plant']} {_solver_label(r)}"
        result.check(f"{label}: every logged input inside the box", r["inputs_in_box"])
        if r["goal_checked"]:
            result.check(f"{label}: every run reaches the goal", r["success_rate"] == 1.0,
                         f"{r['success_rate']:.2f}; failed solves {r['failures']} of "
                         f"{r['samples']}")
    result.notes.append(f"written: {path}")
    return result


def _solver_label(record: dict) -> str:
    if record["solver"] != "osqp":
        return record["solver"]
    return "osqp warm" if record["warm_start"] else "osqp cold"


def _warm_start_table(records: list[dict]) -> Table | None:
    """Per plant with both OSQP rows: the median solve warm and cold, their ratio, and the
    median iterations, measured from the same initial states in the same run."""
    pairs = {}
    for r in records:
        if r["solver"] == "osqp":
            pairs.setdefault(r["plant"], {})["warm" if r["warm_start"] else "cold"] = r
    rows = []
    for plant, pair in pairs.items():
        if len(pair) < 2:
            continue
        warm, cold = pair["warm"], pair["cold"]
        ratio = cold["solve_median_s"] / warm["solve_median_s"]
        rows.append([plant, 1e3 * warm["solve_median_s"], 1e3 * cold["solve_median_s"], ratio,
                     1e3 * cold["solve_cpu_median_s"] / (1e3 * warm["solve_cpu_median_s"]),
                     warm["iterations_median"], cold["iterations_median"],
                     "yes" if ratio >= WARM_START_PAYS else "no"])
    if not rows:
        return None
    return Table(
        "OSQP with and without the warm start (the previous solution shifted by one sample)",
        ["plant", "warm: median solve [ms]", "cold: median solve [ms]", "cold / warm (wall)",
         "cold / warm (CPU)", "warm: median iterations", "cold: median iterations",
         f"pays (>= {WARM_START_PAYS:g}x)"], rows,
        note="The same initial states, in the same run. Drake 1.58's OsqpSolver passes OSQP "
        "the primal start only (its duals start at zero); ClarabelSolver ignores an initial "
        "guess, so Clarabel has no warm-start row.")


def main(argv: Sequence[str] | None = None) -> int:
    return study_main(NAME, TITLE, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
