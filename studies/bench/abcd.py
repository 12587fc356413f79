"""Benchmark of the abstraction core: abstraction + synthesis time and peak memory per case.

``python -m studies.bench.abcd [--quick]`` runs every case ``REPEATS`` times (5; 1 quick),
each in a fresh Python process (so peak RSS is per case, not cumulative), at full size the
first with empty kernel and numba caches (``COLD_FIRST``: the kernels' first compile is
measured there only; quick mode, which the main job runs, loads the cached kernels), prints
the medians and writes
``results/benchmarks/abcd.json``: one record per case with case, dimension, cells, inputs,
transitions, bytes_per_pair, bytes_per_transition, kernel (compiled / table / numpy),
compile_cold_s and compile_cached_s (the kernels' first compile and their cache load, not
part of the times), abstraction_s and synthesis_s (wall) with abstraction_cpu_s and
synthesis_cpu_s (CPU of all threads), load_average_1min, peak_rss_mb, baseline_rss_mb
(resident memory once the interpreter, Drake and the kernels are loaded, before the work),
estimated_mb (the refuse-first estimate), executor, winning_cells (the paper's fixed point:
target cells included), winning_cells_scots (SCOTS's ``WinningDomain::get_size``: target cells
excluded), initial_winning, verification: ``verify_controller``'s independent check
(violations of samples; fine RK4, not timed), and controller_sizes: the controller's bytes as
a list, as dense window tables, compactly encoded and as a C header
(``systems.abcd.compact_controller``, ``systems.abcd.c_export``; not timed).

Cases (``case_names``): the paper's pendulum and unicycle tubes with and without
disturbance (chapter 4.3) and SCOTS v0.2's vehicle example (reach-avoid), the latter also
on the generic path ("full RK4", the compiled kernel, with numpy's abstraction and
synthesis beside it in the same process), to compare like for like with SCOTS, which
integrates every (cell, input); with the suffix ``_inter``, the disturbed tubes and the
vehicle with ``AbstractionOptions(inter_sample=True)``; and past three dimensions
(``systems.abcd.catalog``): a 4-D double integrator with drag (safety beside reach), the
cart-pole from ``cart_pole.sdf``, a 5-D kinematic car; at full size also the 5-D car that
wins, ``car_5d_lane`` (``systems.abcd.car_lane``: a two-layer synthesis, run by
``studies.harness.two_layer_case_run``, with its disturbed Drake closed loops). The child
mode ``--case NAME --record PATH [--controller PATH] [--abstraction PATH] [--seed S]`` runs
one case and is what the parent and ``studies.chapter4`` call. Beside them
(``abcd_specifications``, in this process): the specification cases beyond reach-avoid --
product synthesis time and controller size against plain reach-avoid on the same
abstraction, medians of ``REPEATS`` alternating runs and their ratio (record list
``specifications`` of the JSON).
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from studies.bench.abcd_specifications import (
    specification_case_names,
    specification_record,
    specification_size_table,
    specification_table,
)
from studies.bench.abcd_tables import case_table, size_table, target_table
from studies.harness.abcd_case_run import main as run_case_main
from studies.harness.abcd_case_run import run_case_in_subprocess
from studies.harness.cli import study_main
from studies.harness.config import StudyConfig
from studies.harness.metadata import environment_metadata
from studies.harness.results import StudyResult
from studies.harness.two_layer_case_run import TWO_LAYER_CASES, run_two_layer_case_in_subprocess
from systems.abcd.catalog import PAPER_CASES, case_names, paper_figures
from systems.executors import scheduler_address

NAME = "bench_abcd"
TITLE = "Abstraction-based control: abstraction and synthesis cost per case"
REPEATS = {True: 1, False: 5}
"""Fresh processes per case whose medians are reported (quick, full). Quick timings are not
judged, so one process per case."""

COLD_FIRST = {True: False, False: True}
"""Whether a case's first process runs with empty kernel and numba caches (quick, full): that
recompiles every numba kernel, seconds per case, so only the full benchmark measures it."""

SCOTS_REFERENCE = {
    "abstraction_s": [2.8, 3.05], "synthesis_s": [0.19, 0.21], "peak_rss_mb": 266,
    "provenance": "SCOTS v0.2 examples/vehicle (C++, -O3, one thread), 3 runs one after another "
                  "on a machine of this kind (2 cores), measured once by hand: SCOTS cannot be "
                  "built in CI; PAPER uses the fastest run. An earlier machine of the same kind "
                  "gave 4.34 s and 0.31 s."}
"""SCOTS's own figures for its vehicle example, with where they come from."""

def median_record(records: list[dict]) -> dict:
    """Medians over the fresh processes; a cold-cache first process has its compile apart."""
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


def cold_flags(quick: bool) -> list[bool]:
    """Per fresh process of a case, whether it runs with empty caches (``REPEATS``,
    ``COLD_FIRST``)."""
    return [COLD_FIRST[quick] and repeat == 0 for repeat in range(REPEATS[quick])]


def run(config: StudyConfig) -> StudyResult:
    result = StudyResult(NAME, TITLE)
    result.summary = (
        "The cost of the abstraction core: abstraction and synthesis of every case (the "
        "paper's tubes, SCOTS's vehicle, the plants beyond the paper), each in a fresh "
        "process. Measured: wall and CPU time, peak memory beside its estimate, the kernel's "
        "compile cost, transitions and winning cells; judged by the independent verification "
        "of each controller and, at full size, the targets of the compiled path.")
    directory = config.study_dir(NAME)
    records = []
    names = case_names(config.quick, beyond=True)
    for i, name in enumerate(names):
        runs = [run_case_in_subprocess(name, config.quick, directory / "runs", seed=config.seed,
                                       cold=cold, scheduler=scheduler_address(config.executor))
                for cold in cold_flags(config.quick)]
        records.append(median_record(runs))
        config.report("bench_abcd cases", i + 1, len(names))
    records += _two_layer_records(config, directory)
    result.tables += case_table(records, REPEATS[config.quick], config.quick)
    result.tables.append(target_table(records, config.quick))
    result.tables.append(size_table(records, config.quick))
    specs = [specification_record(name, config.quick, REPEATS[config.quick], config.seed)
             for name in specification_case_names(config.quick)]
    if specs:
        result.tables.append(specification_table(specs, REPEATS[config.quick]))
        result.tables.append(specification_size_table(specs))
    out = Path(config.out_dir) / "benchmarks"
    out.mkdir(parents=True, exist_ok=True)
    payload = {"metadata": environment_metadata(config.seed), "scots_reference": SCOTS_REFERENCE,
               "records": records, "specifications": specs}
    (out / "abcd.json").write_text(json.dumps(payload, indent=2))
    result.notes.append(f"records written to {out / 'abcd.json'}")
    result.notes.append("SCOTS reference: " + SCOTS_REFERENCE["provenance"])
    for r in records:
        if r["case"] in PAPER_CASES:
            result.check(f"{r['case']}: initial state wins", r["initial_winning"],
                         f"value {r['initial_value']}")
        result.check(f"{r['case']}: verify_controller finds no violation",
                     r["verification"]["violations"] == 0, r["verification"]["summary"])
        if "two_layer" in r:
            _two_layer_checks(result, r)
        sizes = r.get("controller_sizes")  # (the two-layer case's record has none)
        if sizes is not None:
            result.check(f"{r['case']}: the compact controller answers as the synthesized one",
                         sizes["compact_lookup_same"],
                         f"{sizes['compact_lookup_states']} random states; "
                         f"{sizes['compact_bytes']} compact bytes, {sizes['list_bytes']} as a list")
        if "numpy_fixed_point_same_result" in r:
            result.check(f"{r['case']}: the numpy fixed point gives the same values and "
                         "inputs", r["numpy_fixed_point_same_result"], "")
            result.check(f"{r['case']}: the numpy abstraction gives the same posts",
                         r["numpy_abstraction_same"], "")
    for r in specs:
        result.check(f"{r['case']}: verify_specification finds no run that breaks it",
                     r["verification"]["passed"], r["verification"]["summary"])
        result.check(f"{r['case']}: the compact product controller answers as the controller",
                     r["product_compact"]["same"], f"{r['product_compact']['bytes']} bytes")
    return result


def _two_layer_records(config: StudyConfig, directory: Path) -> list[dict]:
    """The two-layer cases (``TWO_LAYER_CASES``: the 5-D car that wins), full size only: the
    quick mode, which the main job runs, leaves them out (their reduced size is tested)."""
    if config.quick:
        return []
    return [median_record([run_two_layer_case_in_subprocess(name, False, directory / "runs",
                                                            seed=config.seed, cold=cold)
                           for cold in cold_flags(False)]) for name in TWO_LAYER_CASES]


def _two_layer_checks(result: StudyResult, r: dict) -> None:
    """A two-layer case: its initial state wins, and every disturbed Drake closed loop meets
    the sampled reach-avoid guarantee and succeeds in continuous time."""
    result.check(f"{r['case']}: initial state wins", r["initial_winning"],
                 f"value {r['initial_value']}")
    for kind, loops in r["closed_loops"].items():
        result.check(f"{r['case']}: disturbed Drake closed loops (w {kind}) succeed",
                     loops["success_rate"] == 1.0
                     and loops["sampled_guarantee_met"] == loops["runs"],
                     f"{loops['sampled_guarantee_met']} of {loops['runs']} meet the guarantee, "
                     f"success rate {loops['success_rate']:.3f}")


def main(argv: Sequence[str] | None = None) -> int:
    """The benchmark's command line; with ``--case NAME`` the child mode of one case
    (``studies.harness.abcd_case_run``, which ``run_case_in_subprocess`` starts)."""
    arguments = list(sys.argv[1:] if argv is None else argv)
    if "--case" in arguments:
        return run_case_main(arguments)
    return study_main(NAME, TITLE, run, arguments)


if __name__ == "__main__":
    raise SystemExit(main())
