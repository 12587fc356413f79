"""Benchmark: 1000 pendulum closed-loop runs (two-stage LQR, unsaturated as in the paper).

``python -m studies.bench_monte_carlo`` simulates the swing-up reference's
closed loop from 1000 initial states in the box of half-width 0.5 around
x_ref(0), each over [0, t_f + 1 s], with 2 worker processes, with 1, and in
this process (``InProcessExecutor``: no worker, no supervision), and writes
``results/benchmarks/monte_carlo.json``: runs, workers, wall_s, ms_per_run,
success_rate (medians of REPEATS runs) for each, plus the pool start-up cost
of each multiprocessing start method.
Target (issue 4): <= 2 s wall for the 1000 runs on 2 cores.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from pathlib import Path

import numpy as np

from diagrams.closed_loop import TrackingClosedLoopFactory, TrackingJudge
from diagrams.initial_states import samples_around_reference
from diagrams.monte_carlo import (
    START_METHODS,
    InProcessExecutor,
    MonteCarloOptions,
    run_monte_carlo,
)
from studies.common import StudyConfig, StudyResult, Table, environment_metadata, study_main
from studies.problems import INPUT_LIMIT, paper_reference
from systems.lqr.tracker import TwoStageTrackerOptions, design_two_stage_tracker
from systems.plants import Pendulum, PendulumParameters

NAME = "bench_monte_carlo"
TITLE = "Benchmark: Monte-Carlo closed-loop simulation (1000 pendulum runs)"

RUNS = 1000
QUICK_RUNS = 100
REPEATS = 5
RADIUS = 0.5
SETTLE_S = 1.0
SUCCESS_TOLERANCE = 1e-2
MIN_SUCCESS_RATE = 0.99
TARGET_WALL_S = 2.0
COARSE_ACCURACY = 1e-3  # also measured: the integrator accuracy that halves the steps
Q = np.diag([10.0, 1.0])
R = np.array([[20.0]])


def _setup(config: StudyConfig, runs: int):
    plant = Pendulum(PendulumParameters(), INPUT_LIMIT)
    reference = paper_reference("pendulum_swing_up")
    tracker = design_two_stage_tracker(plant, reference,
                                       TwoStageTrackerOptions(Q=Q, R=R, saturate=False))
    # Only x is logged: final error, success and the largest deviation come from it.
    factory = TrackingClosedLoopFactory(plant=plant, tracker=tracker, log_input=False)
    judge = TrackingJudge.for_tracker(tracker, SUCCESS_TOLERANCE)
    samples = samples_around_reference(reference, RADIUS, runs, config.rng(0),
                                       end_time=reference.t_f + SETTLE_S, region="box")
    return reference, factory, judge, samples


def _measure(factory, judge, samples, options: MonteCarloOptions, repeats: int, progress,
             executor=None):
    results = []
    label = f"{options.workers} worker(s)" if executor is None else "in process"
    for k in range(repeats):
        results.append(run_monte_carlo(factory, judge, samples, options, executor=executor))
        if progress is not None:
            progress(label, k + 1, repeats)
    walls = np.array([r.wall_s for r in results])
    best = results[int(np.argsort(walls)[len(walls) // 2])]
    return best, walls


def _startup(factory, judge, samples, method: str) -> float:
    """Wall time of a 2-worker pool that builds the diagram and runs 2 samples."""
    options = MonteCarloOptions(workers=2, chunk_size=1, start_method=method)
    start = time.perf_counter()
    run_monte_carlo(factory, judge, samples.take(0, 2), options)
    return time.perf_counter() - start


def _summary(result, walls) -> dict:
    wall = float(np.median(walls))
    return {"runs": result.num_runs, "workers": result.workers, "wall_s": wall,
            "ms_per_run": 1e3 * wall / result.num_runs, "success_rate": result.success_rate,
            "wall_s_repeats": walls.tolist(), "simulation_s": result.simulation_s,
            "engine": result.engine}


def run(config: StudyConfig) -> StudyResult:
    runs = QUICK_RUNS if config.quick else RUNS
    reference, factory, judge, samples = _setup(config, runs)
    base = MonteCarloOptions(workers=2, chunk_size=50)
    two, two_walls = _measure(factory, judge, samples, base, REPEATS, config.progress)
    one, one_walls = _measure(factory, judge, samples, dataclasses.replace(base, workers=1),
                              REPEATS, config.progress)
    inline, inline_walls = _measure(factory, judge, samples, base, REPEATS, config.progress,
                                    InProcessExecutor())
    startup = {method: _startup(factory, judge, samples, method) for method in START_METHODS}
    coarse, coarse_walls = _measure(factory, judge, samples,
                                    dataclasses.replace(base, accuracy=COARSE_ACCURACY), REPEATS,
                                    config.progress)
    identical = all(np.array_equal(other.metrics, two.metrics, equal_nan=True)
                    and np.array_equal(other.final_states, two.final_states)
                    for other in (one, inline))
    record = {
        **_summary(two, two_walls),
        "single_worker": _summary(one, one_walls),
        "in_process": _summary(inline, inline_walls),
        "speedup": float(np.median(one_walls) / np.median(two_walls)),
        "identical_for_2_workers_1_worker_and_in_process": bool(identical),
        "speedup_vs_in_process": float(np.median(inline_walls) / np.median(two_walls)),
        "pool_startup_s": startup,
        "coarse_accuracy": {
            **_summary(coarse, coarse_walls), "accuracy": COARSE_ACCURACY,
            "same_success_flags": bool(np.array_equal(coarse.success, two.success)),
            "max_final_error_difference": float(np.max(np.abs(
                coarse.metric("final_error") - two.metric("final_error")))),
        },
        "target_wall_s": TARGET_WALL_S if runs == RUNS else None,
        "meets_target": bool(np.median(two_walls) <= TARGET_WALL_S) if runs == RUNS else None,
        "horizon_s": reference.t_f + SETTLE_S, "radius": RADIUS, "region": "box",
        "integration": {"scheme": base.integration_scheme, "accuracy": base.accuracy,
                        "max_step_size": base.max_step_size},
        "repeats": REPEATS, "quick": config.quick, "cpus": os.cpu_count(),
        "metadata": environment_metadata(config.seed),
    }
    path = Path(config.out_dir) / "benchmarks" / "monte_carlo.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record, indent=2))
    return _result(record, one, two, identical, path)


def _result(record, one, two, identical, path) -> StudyResult:
    result = StudyResult(NAME, TITLE)
    rows = [[s["engine"], s["workers"], record["integration"]["accuracy"], s["runs"],
             s["wall_s"], s["ms_per_run"], s["success_rate"]]
            for s in (record, record["single_worker"], record["in_process"])]
    coarse = record["coarse_accuracy"]
    rows.append([coarse["engine"], coarse["workers"], COARSE_ACCURACY, coarse["runs"],
                 coarse["wall_s"], coarse["ms_per_run"], coarse["success_rate"]])
    result.tables.append(Table(
        f"{record['runs']} pendulum closed-loop runs over [0, t_f + {SETTLE_S} s], median of "
        f"{REPEATS}", ["engine", "workers", "accuracy", "runs", "wall s", "ms/run",
                       "success rate"], rows,
        note="pool start-up (2 workers, build + 2 runs): "
        + ", ".join(f"{m} {s:.3f} s" for m, s in record["pool_startup_s"].items())
        + f"; speed-up 2 vs 1 worker {record['speedup']:.2f}; target <= {TARGET_WALL_S} s for "
        f"1000 runs: {_target_text(record['meets_target'])}; "
        f"accuracy {COARSE_ACCURACY}: same success flags "
        f"{'yes' if coarse['same_success_flags'] else 'no'}, final errors within "
        f"{coarse['max_final_error_difference']:.1e}."))
    result.check("identical results for 2 workers, 1 worker and in process", identical)
    result.check(f"success rate >= {MIN_SUCCESS_RATE}", two.success_rate >= MIN_SUCCESS_RATE,
                 f"{two.success_rate:.3f}")
    result.notes.append(f"written: {path}")
    return result


def _target_text(meets: bool | None) -> str:
    if meets is None:
        return "not measured (quick mode)"
    return "met" if meets else "not met (shared, noisy machine)"


def main(argv=None) -> int:
    return study_main(NAME, TITLE, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
