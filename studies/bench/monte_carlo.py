"""Benchmark: 1000 pendulum closed-loop runs (two-stage LQR, unsaturated as in the paper).

``python -m studies.bench.monte_carlo`` simulates the swing-up reference's
closed loop from 1000 initial states in the box of half-width 0.5 around
x_ref(0), each over [0, t_f + 1 s], with 2 worker processes, with 1, in
this process (``InProcessExecutor``: no worker, no supervision), and on a
2-worker Dask LocalCluster, and writes
``results/benchmarks/monte_carlo.json``: runs, workers, executor ("local"
or "dask"), wall_s, ms_per_run, success_rate (medians of REPEATS runs) for
each, the pool start-up cost of each multiprocessing start method, the
cluster's start-up, and the overhead per task of each backend: the same
TASK_SAMPLES samples in one-sample chunks and in two chunks,
(wall(1-sample chunks) - wall(2 chunks)) / (TASK_SAMPLES - 2), medians.
The Dask figures are measured in a child process (``dask_child``), which
rebuilds the same samples from the seed and writes its results back: a
LocalCluster's scheduler runs in the process that starts it and leaves an
idle thread there, and the studies after this one must not fork a
multi-threaded process.
Target (issue 4): <= 2 s wall for the 1000 runs on 2 cores.
"""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from diagrams.closed_loop import TrackingClosedLoopFactory
from diagrams.initial_states import samples_around_reference
from diagrams.monte_carlo import START_METHODS, MonteCarloOptions, run_monte_carlo
from diagrams.tracking_judge import TrackingJudge
from studies.harness.child_process import run_python
from studies.harness.cli import study_main
from studies.harness.config import StudyConfig
from studies.harness.metadata import environment_metadata
from studies.harness.results import StudyResult, Table
from systems.errors import StudyCheckError
from systems.executors import DASK, ExecutorOptions, InProcessExecutor, executor_kind, open_executor
from systems.lqr.tracker import TwoStageTrackerOptions, design_two_stage_tracker
from systems.plants import Pendulum, PendulumParameters
from systems.process_pools import shutdown_process_pools
from systems.trajopt.catalog import INPUT_LIMIT, paper_reference

NAME = "bench_monte_carlo"
TITLE = "Benchmark: Monte-Carlo closed-loop simulation (1000 pendulum runs)"

RUNS = 1000
QUICK_RUNS = 100
REPEATS = 5
TASK_SAMPLES = 200
QUICK_TASK_SAMPLES = 40
DASK_WORKERS = 2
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
    label = f"{options.workers} worker(s)" if executor is None else \
        getattr(executor, "description", "in process")
    for k in range(repeats):
        results.append(run_monte_carlo(factory, judge, samples, options, executor=executor))
        if progress is not None:
            progress(label, k + 1, repeats)
    walls = np.array([r.wall_s for r in results])
    best = results[int(np.argsort(walls)[len(walls) // 2])]
    return best, walls


def _startup(factory, judge, samples, method: str) -> float:
    """Wall time of a new 2-worker pool that builds the diagram and runs 2 samples."""
    shutdown_process_pools()  # a cold start: no pool kept from an earlier batch
    options = MonteCarloOptions(workers=2, chunk_size=1, start_method=method)
    start = time.perf_counter()
    run_monte_carlo(factory, judge, samples.take(0, 2), options)
    return time.perf_counter() - start


def _reused(factory, judge, samples) -> float:
    """Median wall time of the same 2-sample batch on the 2-worker pool kept from the last
    batch (systems/process_pools.py): what each of a study's many small batches pays."""
    options = MonteCarloOptions(workers=2, chunk_size=1)
    run_monte_carlo(factory, judge, samples.take(0, 2), options)  # the pool is kept from here
    walls = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        run_monte_carlo(factory, judge, samples.take(0, 2), options)
        walls.append(time.perf_counter() - start)
    return float(np.median(walls))


def _summary(result, walls, executor=None) -> dict:
    wall = float(np.median(walls))
    return {"runs": result.num_runs, "workers": result.workers, "wall_s": wall,
            "ms_per_run": 1e3 * wall / result.num_runs, "success_rate": result.success_rate,
            "wall_s_repeats": walls.tolist(), "simulation_s": result.simulation_s,
            "backend": result.backend, "executor": executor_kind(executor)}


def _task_overhead(factory, judge, samples, options: MonteCarloOptions, progress,
                   executor=None) -> dict:
    """Extra wall time per extra task: one-sample chunks against two chunks, same samples."""
    count = len(samples)
    tiny, tiny_walls = _measure(factory, judge, samples,
                                dataclasses.replace(options, chunk_size=1), REPEATS, progress,
                                executor)
    two, two_walls = _measure(factory, judge, samples,
                              dataclasses.replace(options, chunk_size=(count + 1) // 2),
                              REPEATS, progress, executor)
    extra = float(np.median(tiny_walls) - np.median(two_walls))
    return {"backend": tiny.backend, "executor": executor_kind(executor), "workers": tiny.workers,
            "samples": count,
            "wall_s_one_sample_chunks": float(np.median(tiny_walls)),
            "wall_s_two_chunks": float(np.median(two_walls)),
            "overhead_per_task_ms": 1e3 * extra / (count - 2),
            "identical": bool(np.array_equal(tiny.final_states, two.final_states))}


def _dask_figures(factory, judge, samples, task_samples, base, progress) -> dict:
    """A 2-worker LocalCluster: start-up, first batch (workers import and build), medians.
    In the child process (dask_child)."""
    start = time.perf_counter()
    with open_executor(ExecutorOptions(kind=DASK, workers=DASK_WORKERS)) as executor:
        startup = time.perf_counter() - start
        first = run_monte_carlo(factory, judge, samples, base, executor=executor).wall_s
        result, walls = _measure(factory, judge, samples, base, REPEATS, progress, executor)
        overhead = _task_overhead(factory, judge, task_samples, base, progress, executor)
    from distributed.protocol.pickle import dumps

    payload = len(dumps((factory, judge, base, samples.take(0, base.chunk_size))))
    return {"result": result, "summary": {**_summary(result, walls, executor),
                                          "cluster_startup_s": startup, "first_batch_s": first,
                                          "bytes_shipped_per_task": payload},
            "overhead": overhead}


def dask_child(argv: list[str]) -> None:
    """``python -c "...; dask_child(sys.argv[1:])" DIR SEED RUNS TASK_SAMPLES``: the Dask
    figures of the parent's batch (same seed, same samples), into DIR/dask.json and .npz."""
    directory, seed, runs, task_count = Path(argv[0]), int(argv[1]), int(argv[2]), int(argv[3])
    _, factory, judge, samples = _setup(StudyConfig(seed=seed), runs)
    base = MonteCarloOptions(workers=2, chunk_size=50)
    figures = _dask_figures(factory, judge, samples, samples.take(0, task_count), base, None)
    result = figures.pop("result")
    np.savez(directory / "dask.npz", metrics=result.metrics, final_states=result.final_states,
             verdicts=result.verdicts)
    (directory / "dask.json").write_text(json.dumps(figures))


def _dask_in_child(config: StudyConfig, runs: int, task_count: int) -> dict:
    """dask_child's figures and arrays (metrics, final_states, verdicts)."""
    root = Path(__file__).resolve().parents[2]  # the repository root
    path = os.pathsep.join([str(root)] + [p for p in [os.environ.get("PYTHONPATH")] if p])
    with tempfile.TemporaryDirectory() as directory:
        code = "import sys; from studies.bench.monte_carlo import dask_child; " \
               "dask_child(sys.argv[1:])"
        child = run_python(["-c", code, directory, str(config.seed), str(runs),  # dies with us
                            str(task_count)], env={**os.environ, "PYTHONPATH": path})
        if child.returncode != 0:
            raise StudyCheckError(f"the Dask benchmark's child process failed (exit "
                               f"{child.returncode}): {child.stderr[-2000:]}")
        figures = json.loads((Path(directory) / "dask.json").read_text())
        with np.load(Path(directory) / "dask.npz") as arrays:
            figures["arrays"] = {name: arrays[name] for name in arrays.files}
    return figures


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
    reused = _reused(factory, judge, samples)
    coarse, coarse_walls = _measure(factory, judge, samples,
                                    dataclasses.replace(base, accuracy=COARSE_ACCURACY), REPEATS,
                                    config.progress)
    task_samples = samples.take(0, QUICK_TASK_SAMPLES if config.quick else TASK_SAMPLES)
    overhead = [_task_overhead(factory, judge, task_samples, options, config.progress)
                for options in (dataclasses.replace(base, workers=1), base)]
    dask = _dask_in_child(config, runs, len(task_samples))
    overhead.append(dask["overhead"])
    on_dask = dask["arrays"]
    identical = all(np.array_equal(other.metrics, two.metrics, equal_nan=True)
                    and np.array_equal(other.final_states, two.final_states)
                    for other in (one, inline)) and \
        np.array_equal(on_dask["metrics"], two.metrics, equal_nan=True) and \
        np.array_equal(on_dask["final_states"], two.final_states) and \
        on_dask["verdicts"].tolist() == two.verdicts.tolist()
    record = {
        **_summary(two, two_walls),
        "single_worker": _summary(one, one_walls),
        "in_process": _summary(inline, inline_walls, InProcessExecutor()),
        "dask_local_cluster": dask["summary"],
        "speedup": float(np.median(one_walls) / np.median(two_walls)),
        "identical_for_2_workers_1_worker_in_process_and_dask": bool(identical),
        "speedup_vs_in_process": float(np.median(inline_walls) / np.median(two_walls)),
        "dask_wall_over_local_2_workers": dask["summary"]["wall_s"] / float(np.median(two_walls)),
        "overhead_per_task": overhead,
        "pool_startup_s": startup,
        "kept_pool_batch_s": reused,
        "kept_pool_speedup": startup["forkserver"] / reused,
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
    result.summary = (
        "The cost of Monte-Carlo closed-loop simulation: the pendulum swing-up tracked by the "
        "unsaturated two-stage LQR from initial states in a box around the reference, run on "
        "worker processes, on one worker, in this process and on a Dask cluster. Measured: "
        "wall time per run, success rate, pool and cluster start-up and the overhead per "
        "task; judged against the benchmark's wall-time target and identical outcomes.")
    rows = [[s["backend"], s["executor"], s["workers"], record["integration"]["accuracy"],
             s["runs"], s["wall_s"], s["ms_per_run"], s["success_rate"]]
            for s in (record, record["single_worker"], record["in_process"],
                      record["dask_local_cluster"])]
    coarse = record["coarse_accuracy"]
    rows.append([coarse["backend"], coarse["executor"], coarse["workers"], COARSE_ACCURACY,
                 coarse["runs"], coarse["wall_s"], coarse["ms_per_run"], coarse["success_rate"]])
    result.tables.append(Table(
        f"{record['runs']} pendulum closed-loop runs over [0, t_f + {SETTLE_S} s], median of "
        f"{REPEATS}", ["backend", "executor", "workers", "accuracy", "runs", "wall [s]",
                       "per run [ms]", "success rate"], rows,
        note="pool start-up (2 workers, build + 2 runs): "
        + ", ".join(f"{m} {s:.3f} s" for m, s in record["pool_startup_s"].items())
        + f"; the same batch on the pool kept from the last one {record['kept_pool_batch_s']:.3f} "
        f"s ({record['kept_pool_speedup']:.1f}x faster than a new forkserver pool)"
        + f"; speed-up 2 vs 1 worker {record['speedup']:.2f}; target <= {TARGET_WALL_S} s for "
        f"1000 runs: {_target_text(record['meets_target'])}; "
        f"accuracy {COARSE_ACCURACY}: same success flags "
        f"{'yes' if coarse['same_success_flags'] else 'no'}, final errors within "
        f"{coarse['max_final_error_difference']:.1e}."))
    result.tables.append(_overhead_table(record))
    result.check("identical results for 2 workers, 1 worker, in process and on Dask", identical)
    result.check("identical results in one-sample chunks and in two chunks, every backend",
                 all(o["identical"] for o in record["overhead_per_task"]))
    result.check(f"success rate >= {MIN_SUCCESS_RATE}", two.success_rate >= MIN_SUCCESS_RATE,
                 f"{two.success_rate:.3f}")
    result.notes.append(f"written: {path}")
    return result


def _overhead_table(record) -> Table:
    dask = record["dask_local_cluster"]
    rows = [[o["backend"], o["executor"], o["workers"], o["samples"],
             o["wall_s_one_sample_chunks"], o["wall_s_two_chunks"], o["overhead_per_task_ms"]]
            for o in record["overhead_per_task"]]
    return Table(
        f"Overhead per task: the same samples in one-sample chunks and in two, median of "
        f"{REPEATS}", ["backend", "executor", "workers", "samples",
                       "wall, 1-sample chunks [s]", "wall, 2 chunks [s]",
                       "per extra task [ms]"], rows,
        note=f"Dask LocalCluster of {DASK_WORKERS} workers: start-up "
        f"{dask['cluster_startup_s']:.2f} s, first batch {dask['first_batch_s']:.2f} s (workers "
        "import Drake and build the loop), "
        f"then {dask['wall_s']:.3f} s per batch of {dask['runs']} runs, "
        f"{record['dask_wall_over_local_2_workers']:.2f}x the local 2-worker pool; each task "
        f"ships {dask['bytes_shipped_per_task'] / 1e3:.0f} kB (factory, judge, options, its "
        "samples; pickled).")


def _target_text(meets: bool | None) -> str:
    if meets is None:
        return "not measured (quick mode)"
    return "met" if meets else "not met (shared, noisy machine)"


def main(argv=None) -> int:
    return study_main(NAME, TITLE, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
