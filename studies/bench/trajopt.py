"""Benchmark: every trajectory-optimization method beside CasADi + IPOPT, in the same run.

``python -m studies.bench.trajopt [--quick]`` solves, for each problem and
method, the NLP by this toolkit and the same transcription by CasADi + IPOPT
with exact Hessians (:mod:`studies.bench.casadi_baseline`), from the same
straight-line guess: the paper's three problems at N = 20 with t_f fixed to
the paper's value and the cart-pole swing-up at N = 40 (t_f = 2.5), all min
integral u^2 (the full run adds the paper's problems with free t_f, cost
u^2 + 0.1 t_f). Build and solve are timed apart; solve times are medians of 5
solves after one untimed solve that also counts the iterations (the log file
costs time). The table gives the ratio ours / CasADi per (problem, method),
the iterations of both, the time per iteration, and where our solve time goes
(evaluation of constraints and derivatives in our callbacks vs the NLP solver
and Drake). The full run also solves CasADi with IPOPT's limited-memory BFGS
Hessian, which measures what the exact Hessian is worth (Drake passes no
Hessian to SNOPT or IPOPT, so ours are always quasi-Newton), and a second
table gives each case's verdict (:func:`limit_verdict`): target met, missed by
the time in our callbacks, or missed by the solver-and-Drake time alone.

Records go to ``results/benchmarks/trajopt.json``: problem, objective ("fixed
t_f" / "free t_f"), method, N, D, build_s, solve_s, iterations, t_f, cost,
replay_error, quality, success, and the CasADi figures. If casadi cannot be
imported the benchmark says so and times ours alone. Timings on a shared
machine are noisy: compare the ratios of one run.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import statistics
import time
from collections.abc import Sequence

import numpy as np
from pydrake.autodiffutils import ExtractValue, InitializeAutoDiff
from pydrake.solvers import IpoptSolver, MathematicalProgram
from pydrake.solvers import SolverOptions as DrakeSolverOptions

from studies.bench.casadi_baseline import benchmark_casadi, casadi_version
from studies.bench.trajopt_default import default_table
from studies.harness.cli import study_main
from studies.harness.config import StudyConfig
from studies.harness.metadata import environment_metadata
from studies.harness.results import StudyResult, Table, split_table
from systems.errors import SolverFailedError
from systems.trajopt import (
    CollocationOptions,
    MultipleShootingOptions,
    OrthogonalCollocationOptions,
    SingleShootingOptions,
    solve_trajectory,
    straight_line,
)
from systems.trajopt.catalog import PROBLEMS, make_problem

NAME = "bench_trajopt"
TITLE = "Benchmark: trajectory optimization beside CasADi + IPOPT (exact Hessians)"

METHODS = {
    "collocation": CollocationOptions(),
    "collocation_midpoint": CollocationOptions(midpoint_input=True),
    "legendre_D3": OrthogonalCollocationOptions(degree=3),
    "radau_D3": OrthogonalCollocationOptions(degree=3, points="radau"),
    "multiple_shooting": MultipleShootingOptions(),
    "single_shooting": SingleShootingOptions(),
}
QUICK_METHODS = ("collocation", "legendre_D3", "multiple_shooting")
TARGET_RATIO = 2.0
"""The issue's target: every method within 2x of CasADi's solve time, same transcription."""
REPEATS = 5
DEFAULT_REPEATS = {True: 1, False: 3}
"""Repeats of the default-start table (quick, full)."""
SEGMENTS = {"cartpole_swing_up": 40}
DEFAULT_SEGMENTS = 20
SINGLE_SHOOTING_PROBLEMS = ("pendulum_swing_up", "pendulum_moving_start")
"""Single shooting fails on the 3-state system (see studies.chapter2); CasADi has no
counterpart here, so it is timed for ours alone."""

_log = logging.getLogger(__name__)


def _untimed_logging(options):
    return dataclasses.replace(options,
                               solver=dataclasses.replace(options.solver, count_iterations=False))


def cases(quick: bool) -> list[tuple[str, bool, str]]:
    """(problem, fixed t_f, method) of one run."""
    names = list(PROBLEMS) + ["cartpole_swing_up"]
    out = []
    for name in names:
        objectives = (True,) if quick or name == "cartpole_swing_up" else (True, False)
        for fixed in objectives:
            for label in (QUICK_METHODS if quick else METHODS):
                if label == "single_shooting" and name not in SINGLE_SHOOTING_PROBLEMS:
                    continue
                if quick and name == "nonlinear3d_transfer" and label != "collocation":
                    continue
                out.append((name, fixed, label))
    return out


def _with_ipopt(options):
    return dataclasses.replace(options, solver=dataclasses.replace(options.solver,
                                                                   solver="ipopt"))


def _ours(name: str, fixed: bool, label: str, repeats: int, ipopt: bool = False) -> dict:
    problem = make_problem(name, SEGMENTS.get(name, DEFAULT_SEGMENTS), fixed)
    options = _with_ipopt(METHODS[label]) if ipopt else METHODS[label]
    try:
        line = straight_line(problem)  # the peers' guess (not the default's two starts)
        counted = solve_trajectory(problem, options, line)  # warm-up, and the iteration count
        timed = [solve_trajectory(problem, _untimed_logging(options), line)
                 for _ in range(repeats)]
    except SolverFailedError as error:
        return {"success": False, "status": error.status, "quality": "failed"}
    solve = statistics.median(r.solve_s for r in timed)
    evaluation = statistics.median(r.evaluation_s for r in timed)
    return {
        "success": True, "status": counted.status, "quality": counted.quality,
        "quality_detail": counted.quality_detail,
        "build_s": statistics.median(r.build_s for r in timed), "solve_s": solve,
        "solve_runs_s": [r.solve_s for r in timed], "iterations": counted.iterations,
        "solve_per_iteration_ms": 1e3 * solve / max(counted.iterations, 1),
        "evaluations": counted.evaluations, "evaluation_s": evaluation,
        "solver_and_drake_s": solve - evaluation,
        "t_f": counted.t_f, "cost": counted.cost, "replay_error": counted.replay_final_error,
    }


def _casadi(name: str, fixed: bool, label: str, repeats: int, hessian: str) -> dict:
    problem = make_problem(name, SEGMENTS.get(name, DEFAULT_SEGMENTS), fixed)
    record = benchmark_casadi(problem, label, repeats, hessian)
    return {"solve_s": record.solve_s, "build_s": record.build_s,
            "iterations": record.iterations, "cost": record.cost, "t_f": record.t_f,
            "status": record.status, "success": record.success}


def benchmark_case(name: str, fixed: bool, label: str, repeats: int, with_casadi: bool,
                   limited_memory: bool) -> dict:
    """Ours and CasADi's figures for one (problem, objective, method)."""
    N = SEGMENTS.get(name, DEFAULT_SEGMENTS)
    options = METHODS[label]
    record = {"problem": name, "objective": "fixed t_f" if fixed else "free t_f",
              "method": label, "N": N, "D": getattr(options, "degree", None)}
    record |= _ours(name, fixed, label, repeats)
    if limited_memory and label != "single_shooting":
        record["ours_ipopt"] = _ours(name, fixed, label, repeats, ipopt=True)
    if not with_casadi or label == "single_shooting":
        return record
    exact = _casadi(name, fixed, label, repeats, "exact")
    record["casadi"] = exact
    if limited_memory:
        record["casadi_limited_memory"] = _casadi(name, fixed, label, repeats, "limited-memory")
    if record["success"] and exact["success"]:
        record["ratio"] = record["solve_s"] / exact["solve_s"]
        record["within_target"] = record["ratio"] <= TARGET_RATIO
        record["same_optimum"] = abs(record["cost"] - exact["cost"]) <= 1e-4 * abs(exact["cost"])
    return record


def _row(r: dict) -> list:
    casadi = r.get("casadi", {})
    lm = r.get("casadi_limited_memory", {})
    ipopt = r.get("ours_ipopt", {})
    nan = float("nan")
    return [r["problem"], r["objective"], r["method"], r["N"], r.get("quality", "-"),
            r.get("cost", nan), casadi.get("cost", nan), r.get("same_optimum"),
            r.get("iterations", "-"), casadi.get("iterations", "-"), lm.get("iterations", "-"),
            ipopt.get("iterations", "-"), 1e3 * r.get("solve_s", nan),
            1e3 * casadi.get("solve_s", nan), 1e3 * lm.get("solve_s", nan),
            1e3 * ipopt.get("solve_s", nan), r.get("ratio", nan), r.get("within_target"),
            r.get("solve_per_iteration_ms", nan), 1e3 * r.get("evaluation_s", nan),
            1e3 * r.get("solver_and_drake_s", nan), 1e3 * r.get("build_s", nan)]


COLUMNS = ["problem", "objective", "method", "N", "quality", "cost", "casadi cost",
           "same optimum", "iterations", "casadi iterations", "casadi_lm iterations",
           "ours_ipopt iterations", "solve [ms]", "casadi solve [ms]", "casadi_lm solve [ms]",
           "ours_ipopt solve [ms]", "ours / casadi", "within 2x", "per iteration [ms]",
           "evaluation [ms]", "solver and Drake [ms]", "build [ms]"]
KEY_COLUMNS = ["problem", "objective", "method"]
COLUMN_PARTS = [
    ("the solve", ["N", "quality", "cost", "casadi cost", "same optimum"]),
    ("iterations", ["iterations", "casadi iterations", "casadi_lm iterations",
                    "ours_ipopt iterations", "per iteration [ms]"]),
    ("solve time beside the peers", ["solve [ms]", "casadi solve [ms]", "casadi_lm solve [ms]",
                                     "ours_ipopt solve [ms]", "ours / casadi", "within 2x"]),
    ("where our time goes", ["evaluation [ms]", "solver and Drake [ms]", "build [ms]"]),
]
"""The main table (``COLUMNS``, one row per case) as four tables keyed by ``KEY_COLUMNS``."""


FLOOR_BINDINGS = 40
"""Constraint bindings of the floor probe: one per segment of the cart-pole at N = 40."""


def binding_call_floor(repeats: int = 3) -> float:
    """Seconds per binding and evaluation that Drake's IPOPT spends on Python constraints
    doing no work beyond the AutoDiffXd conversion (a linear g = A z on 10 variables each,
    chained like collocation segments): the cost of one more binding, whatever it computes.
    The median over ``repeats`` solves of the same program."""
    n = 5
    A = np.random.default_rng(0).normal(size=(4, 2 * n))
    calls = [0]

    def constraint(z):
        calls[0] += 1
        if z.dtype != object:
            return A @ z
        return InitializeAutoDiff(A @ ExtractValue(z).reshape(-1), A).reshape(-1)

    prog = MathematicalProgram()
    knots = prog.NewContinuousVariables(FLOOR_BINDINGS + 1, n, "z")
    for k in range(FLOOR_BINDINGS):
        prog.AddConstraint(constraint, np.zeros(4), np.zeros(4),
                           np.concatenate([knots[k], knots[k + 1]]))
    prog.AddQuadraticCost(np.eye(knots.size), np.zeros(knots.size), knots.reshape(-1))
    prog.AddBoundingBoxConstraint(1.0, 1.0, knots[0, 0])
    solver, options = IpoptSolver(), DrakeSolverOptions()
    options.SetOption(solver.id(), "print_level", 0)
    per_call = []
    for _ in range(repeats):
        calls[0] = 0
        start = time.perf_counter()
        if not solver.Solve(prog, np.zeros(prog.num_vars()), options).is_success():
            raise SolverFailedError("bench_trajopt: the binding-floor probe did not solve",
                                    status="probe failed")
        per_call.append((time.perf_counter() - start) / max(calls[0], 1))
    return statistics.median(per_call)


def limit_verdict(record: dict) -> str:
    """Why a case misses the target, from its own figures: "met"; "Drake floor" when the
    solver-and-Drake time alone (our callbacks at zero cost, at our iteration count) is above
    the target; else "evaluation" (faster callbacks could still meet it)."""
    exact = record["casadi"]["solve_s"]
    if record["ratio"] <= TARGET_RATIO:
        return "met"
    if record["solver_and_drake_s"] > TARGET_RATIO * exact:
        return "Drake floor"
    return "evaluation"


LIMIT_COLUMNS = ["problem", "objective", "method", "ours / casadi",
                 "solver and Drake / casadi", "casadi_lm / casadi", "ours / casadi_lm",
                 "iterations", "casadi iterations", "verdict"]


def _limits_table(records: list[dict]) -> Table | None:
    """Per case with both CasADi solves: what bounds ours below, and the verdict."""
    rows, verdicts = [], []
    for r in records:
        lm = r.get("casadi_limited_memory", {})
        if "ratio" not in r or not lm.get("success"):
            continue
        exact = r["casadi"]["solve_s"]
        verdicts.append(limit_verdict(r))
        rows.append([r["problem"], r["objective"], r["method"], r["ratio"],
                     r["solver_and_drake_s"] / exact, lm["solve_s"] / exact,
                     r["solve_s"] / lm["solve_s"], r["iterations"],
                     r["casadi"]["iterations"], verdicts[-1]])
    if not rows:
        return None
    hessian_bound = sum(row[5] > TARGET_RATIO for row in rows)
    counts = ", ".join(f"{verdicts.count(v)} {v}" for v in ("met", "evaluation", "Drake floor"))
    return Table(
        f"What bounds the solve time: the {TARGET_RATIO:g}x target per case", LIMIT_COLUMNS, rows,
        note=f"{counts} of {len(rows)} cases. 'solver and Drake / casadi' is the ratio ours "
             "would have with callbacks that cost nothing, at our iteration count: SNOPT's "
             "quasi-Newton iterations and Drake's AutoDiffXd marshalling per call; above "
             f"{TARGET_RATIO:g} ('Drake floor') no faster evaluation can meet the target. "
             "'casadi_lm / casadi' is what the exact Hessian is worth to CasADi's own IPOPT on "
             f"the same NLP: above {TARGET_RATIO:g} on {hessian_bound} of {len(rows)} cases, so "
             "there a first-order interface (MathematicalProgram gives its solvers no Hessian) "
             "misses the target whatever the rest costs.")


MUST_SOLVE = ("collocation", "multiple_shooting")
"""Methods whose solve from the straight line must succeed on every problem (the others are
reported, and a failure is a note; Radau free t_f on the 3-state system, infeasible after
SNOPT's long first steps, is solved by the short-step retry, systems/trajopt/short_steps.py)."""


def _checks(result: StudyResult, records: list[dict]) -> None:
    """Stop on a failed reference; warn (note) on an acceptable one."""
    for r in records:
        label = f"{r['problem']} ({r['objective']}) {r['method']}"
        if not r["success"]:
            result.check(f"{label}: solved", r["method"] not in MUST_SOLVE, r.get("status", ""))
            result.notes.append(f"{label}: the solver failed from the straight line: "
                                f"{r.get('status', '')}")
            continue
        result.check(f"{label}: quality not failed", r["quality"] != "failed",
                     f"{r.get('status', '')} {r.get('quality_detail', '')}")
        if r.get("quality") == "acceptable":
            _log.warning("%s is only acceptable: %s", label, r.get("quality_detail"))
            result.notes.append(f"warning: {label} is only acceptable: {r['quality_detail']}")


def run(config: StudyConfig) -> StudyResult:
    result = StudyResult(NAME, TITLE)
    result.summary = (
        "Every trajectory-optimization method of the toolkit beside the same transcription in "
        "CasADi + IPOPT and beside plain Drake DirectCollocation, from the same guess, on the "
        "paper's problems and the cart-pole swing-up. Measured: each solve (iterations, cost, "
        "status), its median solve time beside the peers' and where that time goes; judged by "
        "each case's verdict on what bounds the solve.")
    version = casadi_version()
    if version is None:
        result.notes.append("casadi cannot be imported (pip install -e '.[bench]'): the CasADi "
                            "baseline is skipped and only our solve times are reported")
    todo = cases(config.quick)
    records = []
    for i, (name, fixed, label) in enumerate(todo):
        config.report("trajopt benchmark", i, len(todo))
        records.append(benchmark_case(name, fixed, label, REPEATS, version is not None,
                                      not config.quick))
    config.report("trajopt benchmark", len(todo), len(todo))
    path = config.study_dir("benchmarks") / "trajopt.json"
    machine = environment_metadata(config.seed)
    path.write_text(json.dumps([r | {"repeats": REPEATS, "machine": machine["machine"],
                                     "versions": machine["versions"],
                                     "casadi_version": version} for r in records], indent=2))
    ratios = [r["ratio"] for r in records if "ratio" in r]
    result.tables += split_table(
        f"Solve time beside CasADi {version or '(not available)'} + IPOPT, median of "
        f"{REPEATS} solves", COLUMNS, [_row(r) for r in records], KEY_COLUMNS, COLUMN_PARTS,
        note="ours: SNOPT (quasi-Newton Hessian: Drake passes none), derivatives generated "
             "from the plant's symbolic form, and (ours_ipopt_*) the same program through "
             "Drake's IPOPT (limited-memory BFGS); CasADi: IPOPT with exact Hessians, and with "
             "its limited-memory BFGS (casadi_lm_*). Same transcription and straight-line guess "
             "on both sides; same_optimum says whether both reached the same cost (else they "
             "solved to different local optima and the times compare different solves). "
             "evaluation_ms is the time in our callbacks (numba-compiled dynamics, numpy "
             "assembly, the AutoDiffXd conversion), solver_and_drake_ms the rest of the solve. "
             f"Target ours/casadi <= {TARGET_RATIO}: "
             f"{sum(r <= TARGET_RATIO for r in ratios)} of {len(ratios)} cases meet it.")
    limits = _limits_table(records)
    if limits is not None:
        result.tables.append(limits)
    floor = binding_call_floor()
    result.notes.append(
        f"Drake's per-binding floor: {1e6 * floor:.0f} us per binding and evaluation for "
        f"{FLOOR_BINDINGS} Python constraints that do no work beyond the AutoDiffXd "
        "conversion (IPOPT), so one binding per segment, which would give Drake's IPOPT the "
        "true sparsity, costs more Python calls than its dense per-binding Jacobian saves")
    _checks(result, records)
    result.tables.append(default_table(config.quick, DEFAULT_REPEATS[config.quick], result))
    result.notes.append(f"records written to {path}")
    return result


def main(argv: Sequence[str] | None = None) -> int:
    return study_main(NAME, TITLE, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
