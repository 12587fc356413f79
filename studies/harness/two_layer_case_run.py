"""One two-layer ABCD case (``systems.abcd.two_layer``), timed, verified and closed in Drake, in a
fresh process.

``run_two_layer_case`` builds ``car_5d_lane`` (``systems.abcd.car_lane``), loads the compiled
kernels before the clocks start, times both layers (wall and CPU), records the peak and
baseline resident memory, checks the combined controller with ``verify_controller`` under the
case's disturbance bound, and runs disturbed Drake closed loops (``diagrams.abcd_loop``) from
the initial state and from random winning cells, judged by ``AbcdJudge`` (none of it timed).
The record has the keys of ``studies.harness.abcd_case_run.run_case`` (so the benchmark's
tables take it) plus the layers' own figures. ``python -m studies.harness.two_layer_case_run
--case NAME --record PATH [--quick] [--seed S]`` is the child that
``run_two_layer_case_in_subprocess`` starts.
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

from diagrams.abcd_loop import AbcdClosedLoopFactory, AbcdJudge, CellRegion
from diagrams.disturbance import BoundedDisturbance
from diagrams.monte_carlo import MonteCarloOptions, MonteCarloSamples, run_monte_carlo
from studies.harness.child_process import run_python
from studies.harness.config import DEFAULT_SEED
from studies.harness.metadata import peak_rss_mb, resident_mb
from systems.abcd import SynthesisOptions, verify_controller
from systems.abcd.car_lane import car_lane_case
from systems.abcd.kernels import compiled_game
from systems.abcd.kernels.compiled_field import CompiledField
from systems.abcd.two_layer import solve_two_layer
from systems.executors import InProcessExecutor

CHILD_MODULE = "studies.harness.two_layer_case_run"
TWO_LAYER_CASES = {"car_5d_lane": car_lane_case}
"""The two-layer cases by name: name -> builder(quick)."""

VERIFY_SAMPLES = {True: 300, False: 2000}
CLOSED_LOOPS = {True: 3, False: 10}
"""Drake closed loops per disturbance kind (the initial state and random winning cells)."""


def run_two_layer_case(name: str, quick: bool, seed: int = DEFAULT_SEED) -> dict:
    """Both layers of case ``name``, timed, then verified and closed in Drake (module docstring)."""
    case = TWO_LAYER_CASES[name](quick)
    problem = case.problem
    start = time.perf_counter()
    compile_s = compiled_game.prepare() + CompiledField(problem.plant).prepare()
    compile_s = max(compile_s, time.perf_counter() - start)
    baseline, load = resident_mb(), os.getloadavg()[0]
    start, cpu = time.perf_counter(), time.process_time()
    cost = np.sum(problem.input_grid.centers() ** 2, axis=1)
    result = solve_two_layer(problem, SynthesisOptions(input_cost=cost))
    total_s, total_cpu_s = time.perf_counter() - start, time.process_time() - cpu
    peak = peak_rss_mb()
    controller, fine_abs, fine_res = result.controller, result.fine_abstraction, result.fine_result
    synthesis_s = result.coarse_result.seconds + fine_res.seconds
    value0 = int(controller.lookup(case.initial_state[None, :])[2][0])
    pairs = (result.coarse_abstraction.num_cells + fine_abs.num_cells) * fine_abs.num_inputs
    storage = result.coarse_abstraction.storage_bytes + fine_abs.storage_bytes
    transitions = result.coarse_abstraction.num_transitions + fine_abs.num_transitions
    verification = verify_controller(problem.plant, fine_abs, controller,
                                     samples=VERIFY_SAMPLES[quick],
                                     disturbance=case.disturbance,
                                     rng=np.random.default_rng([seed, 7]))
    return {"case": name, "quick": quick, "dimension": fine_abs.grid.dim,
            "cells": result.coarse_abstraction.num_cells + fine_abs.num_cells,
            "inputs": fine_abs.num_inputs, "transitions": transitions,
            "storage_mb": storage / 2**20, "bytes_per_transition": storage / max(transitions, 1),
            "bytes_per_pair": storage / pairs,
            "abstraction_s": total_s - synthesis_s, "synthesis_s": synthesis_s,
            "compile_s": compile_s, "abstraction_cpu_s": total_cpu_s, "synthesis_cpu_s": 0.0,
            "load_average_1min": load, "kernel": fine_abs.kernel, "fixed_point": "compiled",
            "executor": "in-process", "peak_rss_mb": peak, "baseline_rss_mb": baseline,
            "estimated_mb": float("nan"), "winning_cells": controller.num_winning,
            "winning_cells_scots": controller.num_winning - controller.num_goal,
            "target_cells": controller.num_goal, "initial_winning": value0 >= 0,
            "initial_value": value0, "levels": result.coarse_result.iterations
            + fine_res.iterations, "inter_sample": bool(fine_abs.inter_sample),
            "verification": {"samples": verification.checked,
                             "violations": verification.violations,
                             "by_kind": verification.by_kind,
                             "summary": verification.summary()},
            "diagnostics": "", "note": case.note,
            "two_layer": {"coarse_cells": result.coarse_abstraction.num_cells,
                          "coarse_winning": result.coarse_result.num_winning,
                          "coarse_s": result.coarse_seconds, "fine_s": result.fine_seconds,
                          "fine_grid_cells": fine_abs.grid.num_cells,
                          "fine_domain_cells": fine_abs.num_cells,
                          "fine_winning": fine_res.num_winning},
            "closed_loops": _closed_loops(case, result, quick, seed)}


def _closed_loops(case, result, quick: bool, seed: int) -> dict:
    """Disturbed Drake closed loops (uniform and vertex w, |w| <= the case's W) from the initial
    state and random winning cells, each V(x0) + 1 samples long: runs and guarantees met."""
    controller, fine_abs = result.controller, result.fine_abstraction
    grid = controller.grid
    rng = np.random.default_rng([seed, 11])
    active = controller.cells[controller.value > 0]
    chosen = rng.choice(active, size=min(CLOSED_LOOPS[quick] - 1, active.size), replace=False)
    x0 = np.vstack([case.initial_state[None, :], grid.centers(np.sort(chosen))])
    values = controller.lookup(x0)[2].astype(float)
    x0, values = x0[values > 0], values[values > 0]
    domain = np.zeros(grid.num_cells, dtype=bool)
    domain[fine_abs.domain_cells] = True
    goal = np.zeros(grid.num_cells, dtype=bool)
    goal[controller.cells[controller.value == 0]] = True
    avoid = np.zeros(grid.num_cells, dtype=bool)
    avoid[fine_abs.domain_cells[fine_abs.avoid_cells]] = True
    judge = AbcdJudge.for_controller(controller, CellRegion(grid, domain), CellRegion(grid, goal),
                                     CellRegion(grid, avoid))
    out = {}
    for kind in ("uniform", "vertex"):
        samples = MonteCarloSamples(x0, np.zeros(len(x0)), (values + 1.0) * controller.tau,
                                    rng.integers(0, 2**31 - 1, size=len(x0)))
        factory = AbcdClosedLoopFactory(case.problem.plant, controller,
                                        BoundedDisturbance(case.disturbance, controller.tau,
                                                           kind))
        # In this process: the car's plant is built by a function (its vector field does not
        # pickle), and a handful of runs do not need a pool.
        outcome = run_monte_carlo(factory, judge, samples, MonteCarloOptions(
            workers=1, chunk_size=len(x0), max_step_size=controller.tau / 10),
            executor=InProcessExecutor())
        met = outcome.metric("sampled_guarantee_met")
        out[kind] = {"runs": outcome.num_runs, "success_rate": outcome.success_rate,
                     "sampled_guarantee_met": int(np.count_nonzero(met == 1.0)),
                     "steps_in_avoid": int(np.nansum(outcome.metric("steps_in_avoid")))}
    return out


def run_two_layer_case_in_subprocess(name: str, quick: bool, workdir: Path,
                                     seed: int = DEFAULT_SEED, cold: bool = False) -> dict:
    """``run_two_layer_case`` in a fresh interpreter (peak RSS is this case's alone); ``cold``:
    with empty kernel and numba caches."""
    workdir.mkdir(parents=True, exist_ok=True)
    record_path = workdir / f"{name}_record.json"
    command = ["-m", CHILD_MODULE, "--case", name, "--record", str(record_path), "--seed",
               str(int(seed))] + (["--quick"] if quick else [])
    with tempfile.TemporaryDirectory(dir=workdir, prefix="cold-cache-") as cache:
        env = dict(os.environ)
        if cold:
            env.update(DGC_KERNEL_DIR=cache, NUMBA_CACHE_DIR=cache)
        completed = run_python(command, env=env)
    if completed.returncode != 0:
        raise RuntimeError(f"case {name} failed:\n{completed.stderr[-4000:]}")
    record = json.loads(record_path.read_text())
    record["cold_cache"] = cold
    return record


def main(argv: Sequence[str] | None = None) -> int:
    """The child: run one two-layer case and write its record as JSON."""
    parser = argparse.ArgumentParser(prog=f"python -m {CHILD_MODULE}")
    parser.add_argument("--case", required=True, choices=sorted(TWO_LAYER_CASES))
    parser.add_argument("--record", type=Path, required=True)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED)
    known = parser.parse_args(argv)
    record = run_two_layer_case(known.case, known.quick, known.seed)
    known.record.write_text(json.dumps(record))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
