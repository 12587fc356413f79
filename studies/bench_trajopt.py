"""Benchmark: time every trajectory-optimization method on the paper's three problems.

``python -m studies.bench_trajopt [--quick]`` solves each (problem, method) at
N = 20 several times (median of >= 5, after one untimed warm-up solve, so
imports and first-call costs are excluded), with build and solve timed apart,
and writes ``results/benchmarks/trajopt.json``: a list of records with problem,
method, N, D, build_s, solve_s, iterations, t_f, cost, replay_error, success.

Timed solves run with ``count_iterations=False`` (the SNOPT log file costs
time); the iteration count comes from one extra solve that writes the log.
Targets on the 2-core machine: pendulum collocation solve <= 30 ms, multiple
shooting <= 100 ms; 3-state problem <= 200 ms for both.
"""

from __future__ import annotations

import dataclasses
import json
import statistics
from collections.abc import Sequence

from studies.common import StudyConfig, StudyResult, Table, environment_metadata, study_main
from studies.problems import PAPER_CPU_SECONDS, PROBLEMS, make_problem
from systems.errors import SolverFailedError
from systems.trajopt import (
    CollocationOptions,
    MultipleShootingOptions,
    OrthogonalCollocationOptions,
    SingleShootingOptions,
    solve_trajectory,
)

NAME = "bench_trajopt"
TITLE = "Benchmark: trajectory optimization solve times (N = 20)"

METHODS = {
    "collocation": CollocationOptions(),
    "legendre_D3": OrthogonalCollocationOptions(degree=3),
    "radau_D3": OrthogonalCollocationOptions(degree=3, points="radau"),
    "multiple_shooting": MultipleShootingOptions(),
    "single_shooting": SingleShootingOptions(),
}
TARGET_SOLVE_S = {
    ("pendulum", "collocation"): 0.030, ("pendulum", "multiple_shooting"): 0.100,
    ("nonlinear3d", "collocation"): 0.200, ("nonlinear3d", "multiple_shooting"): 0.200,
}
LIMITS = {
    "collocation": "SNOPT iterations; constraints evaluated in C++ (Drake DirectCollocation)",
    "legendre_D3": "SNOPT iterations x Drake symbolic-Expression constraint evaluation "
                   "(D = 3 defects per segment)",
    "radau_D3": "as legendre_D3",
    "multiple_shooting": "SNOPT iterations x Python evaluation of the vectorized RK4 defects "
                         "(about 0.6 ms pendulum, 1.1 ms 3-state per evaluation)",
    "single_shooting": "Python forward-mode RK4 through all 80 substeps per evaluation",
}
REPEATS = 5
NUM_SEGMENTS = 20


def _untimed_logging(options):
    return dataclasses.replace(options,
                               solver=dataclasses.replace(options.solver, count_iterations=False))


def _cases(config: StudyConfig):
    for name in PROBLEMS:
        for fixed in ((False,) if config.quick else (False, True)):
            for label in METHODS:
                if config.quick and label not in ("collocation", "multiple_shooting"):
                    continue
                if label == "single_shooting" and name == "nonlinear3d_transfer":
                    continue  # fails (SNOPT infeasible), see studies.chapter2
                yield name, fixed, label


def benchmark_case(name: str, fixed: bool, label: str, repeats: int) -> dict:
    """Median build and solve time of one (problem, method) over ``repeats`` solves."""
    problem = make_problem(name, NUM_SEGMENTS, fixed)
    options = METHODS[label]
    record = {"problem": name, "objective": "fixed t_f" if fixed else "free t_f",
              "method": label, "N": NUM_SEGMENTS, "D": getattr(options, "degree", None)}
    try:
        counted = solve_trajectory(problem, options)  # warm-up, and the iteration count
        timed = [solve_trajectory(problem, _untimed_logging(options)) for _ in range(repeats)]
    except SolverFailedError as error:
        return record | {"success": False, "status": error.status}
    build = statistics.median(r.build_s for r in timed)
    solve = statistics.median(r.solve_s for r in timed)
    plant = "nonlinear3d" if name.startswith("nonlinear3d") else "pendulum"
    target = TARGET_SOLVE_S.get((plant, label))
    paper = PAPER_CPU_SECONDS[name]["multiple_shooting" if "shooting" in label
                                    else "collocation"]
    return record | {
        "success": True, "status": counted.status, "build_s": build, "solve_s": solve,
        "solve_runs_s": [r.solve_s for r in timed], "iterations": counted.iterations,
        "solve_per_iteration_ms": 1e3 * solve / max(counted.iterations, 1),
        "t_f": counted.t_f, "cost": counted.cost, "replay_error": counted.replay_final_error,
        "target_solve_s": target, "meets_target": None if target is None else solve <= target,
        "paper_cpu_s": paper, "paper_over_ours": paper / (build + solve),
        "limited_by": LIMITS[label],
    }


def run(config: StudyConfig) -> StudyResult:
    result = StudyResult(NAME, TITLE)
    cases = list(_cases(config))
    records = []
    for i, (name, fixed, label) in enumerate(cases):
        config.report("trajopt benchmark", i, len(cases))
        records.append(benchmark_case(name, fixed, label, REPEATS))
    config.report("trajopt benchmark", len(cases), len(cases))
    path = config.study_dir("benchmarks") / "trajopt.json"
    # A plain list of records, as the issue asks; seed, versions and machine are in
    # results/bench_trajopt/summary.json (written by study_main) and in each record.
    machine = environment_metadata(config.seed)
    path.write_text(json.dumps([r | {"repeats": REPEATS, "machine": machine["machine"],
                                     "versions": machine["versions"]} for r in records],
                               indent=2))
    rows = [[r["problem"], r["objective"], r["method"], r.get("iterations", "-"),
             1e3 * r.get("build_s", float("nan")), 1e3 * r.get("solve_s", float("nan")),
             r.get("target_solve_s"), r.get("meets_target"), r.get("paper_cpu_s"),
             r.get("paper_over_ours", float("nan")), r["success"]] for r in records]
    result.tables.append(Table(
        "Trajectory optimization at N = 20: median of 5 solves", ["problem", "objective",
        "method", "iterations", "build_ms", "solve_ms", "target_s", "meets_target",
        "paper_cpu_s", "paper/ours", "success"], rows,
        note="Limits: " + "; ".join(f"{k}: {v}" for k, v in LIMITS.items())
             + ". Free t_f is flat in these problems, which costs SNOPT iterations."))
    for r in records:
        if r["method"] in ("collocation", "multiple_shooting"):
            result.check(f"{r['problem']} ({r['objective']}) {r['method']}: solved", r["success"],
                         r.get("status", ""))
    result.notes.append(f"records written to {path}")
    return result


def main(argv: Sequence[str] | None = None) -> int:
    return study_main(NAME, TITLE, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
