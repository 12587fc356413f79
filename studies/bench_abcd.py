"""Benchmark of the abstraction core: abstraction + synthesis time and peak memory per case.

``python -m studies.bench_abcd [--quick]`` runs every case ``REPEATS`` times (5; 2 quick),
each in a fresh Python process (so peak RSS is per case, not cumulative), the first with
empty kernel and numba caches, prints the medians and writes
``results/benchmarks/abcd.json``: one record per case with case, dimension, cells, inputs,
transitions, bytes_per_pair, bytes_per_transition, engine (compiled / table / numpy),
compile_cold_s and compile_cached_s (the kernels' first compile and their cache load, not
part of the times), abstraction_s and synthesis_s (wall) with abstraction_cpu_s and
synthesis_cpu_s (CPU of all threads), load_average_1min, peak_rss_mb, baseline_rss_mb
(resident memory once the interpreter, Drake and the kernels are loaded, before the work),
estimated_mb (the refuse-first estimate), executor, winning_cells (the paper's fixed point:
target cells included), winning_cells_scots (SCOTS's ``WinningDomain::get_size``: target cells
excluded), initial_winning, and verification: ``verify_controller``'s independent check
(violations of samples; fine RK4, not timed).

Cases (``case_names``): the paper's pendulum and unicycle tubes with and without
disturbance (chapter 4.3) and SCOTS v0.2's vehicle example (reach-avoid), the latter also
on the generic path ("full RK4", the compiled kernel, with numpy's abstraction and
synthesis beside it in the same process), to compare like for like with SCOTS, which
integrates every (cell, input); with the suffix ``_inter``, the disturbed tubes and the
vehicle with ``AbstractionOptions(inter_sample=True)``; and past three dimensions
(``systems.abcd.catalog``): a 4-D double integrator with drag (safety beside reach), the
cart-pole from ``cart_pole.sdf``, a 5-D kinematic car. The child mode ``--case NAME --record
PATH [--controller PATH] [--abstraction PATH] [--seed S]`` runs one case and is what the
parent and ``studies.chapter4`` call.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from studies.common import (
    DEFAULT_SEED,
    StudyConfig,
    StudyResult,
    environment_metadata,
    peak_rss_mb,
    resident_mb,
    study_main,
)
from systems.abcd.catalog import PAPER_CASES, CaseSetup, case_names, paper_figures, setup_case
from systems.executors import ExecutorOptions, executor_kind, open_executor, scheduler_address

NAME = "bench_abcd"
TITLE = "Abstraction-based control: abstraction and synthesis cost per case"
REPEATS = {True: 2, False: 5}
"""Fresh processes per case whose medians are reported (quick, full)."""

SCOTS_REFERENCE = {
    "abstraction_s": [2.8, 3.05], "synthesis_s": [0.19, 0.21], "peak_rss_mb": 266,
    "provenance": "SCOTS v0.2 examples/vehicle (C++, -O3, one thread), 3 runs one after another "
                  "on a machine of this kind (2 cores), measured once by hand: SCOTS cannot be "
                  "built in CI; PAPER uses the fastest run. An earlier machine of the same kind "
                  "gave 4.34 s and 0.31 s."}
"""SCOTS's own figures for its vehicle example, with where they come from."""

VERIFY_SAMPLES = {True: 300, False: 2000}
"""Points ``verify_controller`` checks per case (quick, full)."""
def run_case(name: str, quick: bool, controller_path: Path | None = None,
             abstraction_path: Path | None = None, seed: int = DEFAULT_SEED,
             executor=None) -> dict:
    """Abstraction + reach(-avoid) synthesis of one case, timed, then verified; optionally saved.

    ``executor``: where the abstraction's chunks of cells run (None: in this process).

    The compiled kernels are loaded (compiled on first use) before the clocks start and
    that time is recorded apart, as ``compile_s``.
    """
    from studies.bench_abcd_measure import estimate_mb, extra_games, prepare
    from systems.abcd import Controller, SynthesisOptions, abstract_plant, solve_reach

    setup = setup_case(name, quick)
    compile_s, engine = prepare(setup)
    baseline = resident_mb()
    load = os.getloadavg()[0]
    start, cpu = time.perf_counter(), time.process_time()
    abstraction = abstract_plant(setup.plant, setup.grid, setup.input_grid, setup.options,
                                 domain=setup.domain, avoid=setup.avoid, executor=executor)
    abstraction_s, abstraction_cpu_s = time.perf_counter() - start, time.process_time() - cpu
    start, cpu = time.perf_counter(), time.process_time()
    # Least effort among the inputs of equal worst-case value (SCOTS takes the first).
    least_effort = SynthesisOptions(input_cost=np.sum(abstraction.inputs**2, axis=1))
    result = solve_reach(abstraction, setup.target, avoid=setup.avoid, options=least_effort)
    synthesis_s, synthesis_cpu_s = time.perf_counter() - start, time.process_time() - cpu
    peak = peak_rss_mb()
    extra = extra_games(name, setup, abstraction, result, least_effort)
    controller = Controller.from_synthesis(abstraction, result)
    if controller_path is not None:
        controller.save(controller_path)
    if abstraction_path is not None:
        abstraction.save(abstraction_path)
    initial = bool(controller.winning_index(setup.initial_state[None, :])[0] >= 0)
    assert engine == abstraction.engine, (engine, abstraction.engine)
    return {"case": name, "quick": quick, "cells": abstraction.num_cells,
            "inputs": abstraction.num_inputs, "dimension": abstraction.grid.dim,
            "transitions": abstraction.num_transitions,
            "storage_mb": abstraction.storage_bytes / 2**20,
            "bytes_per_transition": abstraction.bytes_per_transition,
            "bytes_per_pair": abstraction.storage_bytes / (abstraction.num_cells
                                                           * abstraction.num_inputs),
            "abstraction_s": abstraction_s, "synthesis_s": synthesis_s, "compile_s": compile_s,
            "abstraction_cpu_s": abstraction_cpu_s, "synthesis_cpu_s": synthesis_cpu_s,
            "load_average_1min": load,
            "engine": abstraction.engine, "synthesis_engine": least_effort.engine,
            "executor": executor_kind(executor), "peak_rss_mb": peak,
            "baseline_rss_mb": baseline,
            "estimated_mb": estimate_mb(setup, abstraction),
            "winning_cells": result.num_winning,
            "winning_cells_scots": result.num_winning - result.num_goal,
            "target_cells": result.num_goal, "initial_winning": initial,
            "levels": result.iterations,
            "initial_value": int(controller.lookup(setup.initial_state[None, :])[2][0]),
            "inter_sample": bool(abstraction.inter_sample),
            "verification": _verify(setup, abstraction, controller, quick, seed),
            "diagnostics": "" if initial else _diagnostics(setup, abstraction, result),
            "note": setup.note, **extra}


def _diagnostics(setup: CaseSetup, abstraction, result) -> str:
    """Why the initial state loses (``diagnose_synthesis``), for the report; not timed."""
    from systems.abcd import diagnose_synthesis

    return diagnose_synthesis(abstraction, result, initial_state=setup.initial_state,
                              tube=setup.tube, reference=setup.reference,
                              disturbance_bound=setup.options.disturbance_bound).summary()


def _verify(setup: CaseSetup, abstraction, controller, quick: bool, seed: int) -> dict:
    """``verify_controller`` on the case (not part of the timed synthesis)."""
    from systems.abcd import verify_controller

    if not np.any(controller.value > 0):
        return {"samples": 0, "violations": 0, "summary": "nothing to verify (no cell needs "
                "an input)"}
    v = verify_controller(setup.plant, abstraction, controller, samples=VERIFY_SAMPLES[quick],
                          disturbance=setup.options.disturbance_bound,
                          rng=np.random.default_rng([seed, 7]))
    return {"samples": v.checked, "violations": v.violations, "by_kind": v.by_kind,
            "between_samples_violations": v.between_samples_violations,
            "inter_sample_checked": v.inter_sample_checked, "substeps": v.substeps,
            "tolerance_cells": v.tolerance_cells, "seconds": v.seconds,
            "offending_cells": v.offending_cells[:20].tolist(), "summary": v.summary()}


def run_case_in_subprocess(name: str, quick: bool, workdir: Path,
                           controller_path: Path | None = None,
                           abstraction_path: Path | None = None,
                           seed: int = DEFAULT_SEED, cold: bool = False,
                           scheduler: str | None = None) -> dict:
    """``run_case`` in a fresh interpreter, so that peak RSS is this case's alone.

    ``cold``: with empty kernel and numba caches, so ``compile_s`` is a first compile.
    ``scheduler``: a Dask scheduler address; the child joins that cluster and sends the
    abstraction's chunks of cells there (``systems.executors.scheduler_address``).
    """
    workdir.mkdir(parents=True, exist_ok=True)
    record_path = workdir / f"{name}_record.json"
    command = [sys.executable, "-m", "studies.bench_abcd", "--case", name, "--record",
               str(record_path), "--seed", str(int(seed))]
    if quick:
        command.append("--quick")
    if controller_path is not None:
        command += ["--controller", str(controller_path)]
    if abstraction_path is not None:
        command += ["--abstraction", str(abstraction_path)]
    if scheduler is not None:
        command += ["--scheduler", scheduler]
    with tempfile.TemporaryDirectory(dir=workdir, prefix="cold-cache-") as cache:
        env = dict(os.environ)
        if cold:
            env.update(DGC_KERNEL_DIR=cache, NUMBA_CACHE_DIR=cache)
        completed = subprocess.run(command, capture_output=True, text=True, check=False,
                                   env=env)
    if completed.returncode != 0:
        raise RuntimeError(f"case {name} failed:\n{completed.stderr[-4000:]}")
    record = json.loads(record_path.read_text())
    record["cold_cache"] = cold
    return record


def median_record(records: list[dict]) -> dict:
    """Medians over the fresh processes; the first ran with cold caches (its compile apart)."""
    out = dict(records[0])
    for key in ("abstraction_s", "synthesis_s", "abstraction_cpu_s", "synthesis_cpu_s",
                "load_average_1min", "peak_rss_mb", "baseline_rss_mb", "safety_compiled_s",
                "safety_numpy_s", "synthesis_numpy_s", "abstraction_numpy_s"):
        if key in out:
            out[key] = float(np.median([r[key] for r in records]))
            out[f"{key}_all"] = [r[key] for r in records]
    out["compile_cold_s"] = records[0]["compile_s"] if records[0]["cold_cache"] else None
    cached = [r["compile_s"] for r in records if not r["cold_cache"]]
    out["compile_cached_s"] = float(np.median(cached)) if cached else None
    out["total_s"] = out["abstraction_s"] + out["synthesis_s"]
    paper = paper_figures(out["case"])
    out["paper_total_s"] = paper["abstraction_s"] + paper["synthesis_s"]
    out["paper_ram_gb"] = paper["ram_gb"]
    if out["case"].startswith("scots"):
        out["scots_reference"] = SCOTS_REFERENCE
    out["repeats"] = len(records)
    return out


def run(config: StudyConfig) -> StudyResult:
    from studies.bench_abcd_tables import case_table, target_table

    result = StudyResult(NAME, TITLE)
    directory = config.study_dir(NAME)
    records = []
    names = case_names(config.quick, beyond=True)
    for i, name in enumerate(names):
        runs = [run_case_in_subprocess(name, config.quick, directory / "runs", seed=config.seed,
                                       cold=repeat == 0,
                                       scheduler=scheduler_address(config.executor))
                for repeat in range(REPEATS[config.quick])]
        records.append(median_record(runs))
        config.report("bench_abcd cases", i + 1, len(names))
    result.tables.append(case_table(records, REPEATS[config.quick], config.quick))
    result.tables.append(target_table(records, config.quick))
    out = Path(config.out_dir) / "benchmarks"
    out.mkdir(parents=True, exist_ok=True)
    payload = {"metadata": environment_metadata(config.seed), "scots_reference": SCOTS_REFERENCE,
               "records": records}
    (out / "abcd.json").write_text(json.dumps(payload, indent=2))
    result.notes.append(f"records written to {out / 'abcd.json'}")
    result.notes.append("SCOTS reference: " + SCOTS_REFERENCE["provenance"])
    for r in records:
        if r["case"] in PAPER_CASES:
            result.check(f"{r['case']}: initial state wins", r["initial_winning"],
                         f"value {r['initial_value']}")
        result.check(f"{r['case']}: verify_controller finds no violation",
                     r["verification"]["violations"] == 0, r["verification"]["summary"])
        if "numpy_engine_same_result" in r:
            result.check(f"{r['case']}: the numpy synthesis engine gives the same values and "
                         "inputs", r["numpy_engine_same_result"], "")
            result.check(f"{r['case']}: the numpy abstraction gives the same posts",
                         r["numpy_abstraction_same"], "")
    return result


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument("--case")
    parser.add_argument("--record", type=Path)
    parser.add_argument("--controller", type=Path)
    parser.add_argument("--abstraction", type=Path)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED)
    parser.add_argument("--scheduler")
    known, rest = parser.parse_known_args(argv)
    if known.case is not None:
        options = ExecutorOptions(kind="dask", scheduler=known.scheduler) if known.scheduler \
            else ExecutorOptions()
        with open_executor(options) as executor:
            record = run_case(known.case, known.quick, known.controller, known.abstraction,
                              known.seed, executor)
        known.record.write_text(json.dumps(record))
        return 0
    forwarded = list(rest) + (["--quick"] if known.quick else []) + (
        ["--scheduler", known.scheduler] if known.scheduler else [])
    return study_main(NAME, TITLE, run, forwarded)


if __name__ == "__main__":
    raise SystemExit(main())
