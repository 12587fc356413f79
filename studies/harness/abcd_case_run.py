"""One ABCD case's abstraction and synthesis, timed and verified, in a fresh process.

``run_case`` builds a case of ``systems.abcd.catalog``, loads (or compiles) its kernels
before the clocks start, times the abstraction and the reach(-avoid) synthesis (wall and
CPU), records the peak and baseline resident memory, checks the controller with
``verify_controller`` (not timed) and optionally saves the controller and the abstraction.
``run_case_in_subprocess`` runs it in a fresh interpreter (``python -m
studies.harness.abcd_case_run --case NAME --record PATH [--controller PATH]
[--abstraction PATH] [--seed S] [--scheduler ADDRESS] [--quick]``), so that the peak
memory is the case's alone. Chapter 4 and the ABCD benchmark both run their cases so.
This module is that child's whole import: the harness's config, metadata and the library.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from studies.harness.abcd_case_measure import (
    controller_sizes,
    estimate_mb,
    extra_games,
    prepare,
)
from studies.harness.child_process import run_python
from studies.harness.config import DEFAULT_SEED
from studies.harness.metadata import peak_rss_mb, resident_mb
from systems.abcd import (
    Controller,
    SynthesisOptions,
    abstract_plant,
    diagnose_synthesis,
    solve_reach,
    verify_controller,
)
from systems.abcd.catalog import CaseSetup, setup_case
from systems.executors import ExecutorOptions, executor_kind, open_executor
from systems.process_pools import preload

CHILD_MODULE = "studies.harness.abcd_case_run"
"""What ``run_case_in_subprocess`` runs with ``python -m``."""
preload((CHILD_MODULE,))  # the fork server imports it, so each case's child starts at once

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
    setup = setup_case(name, quick)
    compile_s, kernel = prepare(setup)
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
    assert kernel == abstraction.kernel, (kernel, abstraction.kernel)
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
            "kernel": abstraction.kernel, "fixed_point": least_effort.fixed_point,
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
            "controller_sizes": controller_sizes(controller, np.random.default_rng([seed, 8])),
            "note": setup.note, **extra}


def _diagnostics(setup: CaseSetup, abstraction, result) -> str:
    """Why the initial state loses (``diagnose_synthesis``), for the report; not timed."""
    return diagnose_synthesis(abstraction, result, initial_state=setup.initial_state,
                              tube=setup.tube, reference=setup.reference,
                              disturbance_bound=setup.options.disturbance_bound).summary()


def _verify(setup: CaseSetup, abstraction, controller, quick: bool, seed: int) -> dict:
    """``verify_controller`` on the case (not part of the timed synthesis)."""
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
    command = ["-m", CHILD_MODULE, "--case", name, "--record", str(record_path), "--seed",
               str(int(seed))]
    if quick:
        command.append("--quick")
    if controller_path is not None:
        command += ["--controller", str(controller_path)]
    if abstraction_path is not None:
        command += ["--abstraction", str(abstraction_path)]
    if scheduler is not None:
        command += ["--scheduler", scheduler]
    with tempfile.TemporaryDirectory(dir=workdir, prefix="cold-cache-") as cache:
        # a cold run needs a new interpreter (the caches are read at import); a warm one is
        # forked from the fork server, which has imported this module already
        env = {**os.environ, "DGC_KERNEL_DIR": cache, "NUMBA_CACHE_DIR": cache} if cold else None
        completed = run_python(command, env=env)  # dies with this process
    if completed.returncode != 0:
        raise RuntimeError(f"case {name} failed:\n{completed.stderr[-4000:]}")
    record = json.loads(record_path.read_text())
    record["cold_cache"] = cold
    return record


def main(argv: Sequence[str] | None = None) -> int:
    """The child: run one case and write its record as JSON."""
    parser = argparse.ArgumentParser(prog=f"python -m {CHILD_MODULE}")
    parser.add_argument("--case", required=True)
    parser.add_argument("--record", type=Path, required=True)
    parser.add_argument("--controller", type=Path)
    parser.add_argument("--abstraction", type=Path)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED)
    parser.add_argument("--scheduler")
    known = parser.parse_args(argv)
    options = ExecutorOptions(kind="dask", scheduler=known.scheduler) if known.scheduler \
        else ExecutorOptions()
    with open_executor(options) as executor:
        record = run_case(known.case, known.quick, known.controller, known.abstraction,
                          known.seed, executor)
    known.record.write_text(json.dumps(record))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
