"""The tables of ``studies.bench.abcd``: every case, the targets of the compiled path, and the
controllers' sizes before and after the compact encoding."""

from __future__ import annotations

from studies.harness.results import Table, split_table

TARGETS_4D = {"seconds": 15.0, "mb": 2048.0}
TARGETS_5D = {"seconds": 60.0, "mb": 6144.0}
"""Abstraction + synthesis on this machine (full sizes)."""


CASE_PARTS = [
    ("size and result", ["n", "cells", "inputs", "transitions", "winning cells (with target)",
                         "winning cells (SCOTS: without)", "initial wins", "verification"]),
    ("time beside the paper and SCOTS",
     ["kernel", "compile s (cold cache)", "kernel load s (cached)", "abstraction s",
      "synthesis s", "total s", "paper/SCOTS total s", "ratio"]),
    ("memory beside the paper and SCOTS",
     ["bytes / pair", "bytes / transition", "peak RSS MB", "RSS before the work MB",
      "estimate MB (numpy arrays)", "paper/SCOTS MB"]),
]
"""The case table's columns after ``case``, as three tables (size, time, memory)."""


def case_table(records: list[dict], repeats: int, quick: bool) -> list[Table]:
    """One row per case, split by ``CASE_PARTS`` into tables keyed by the case."""
    rows = [[r["case"], r["dimension"], r["cells"], r["inputs"], r["transitions"],
             r["bytes_per_pair"], r["bytes_per_transition"], r["kernel"],
             r["compile_cold_s"], r["compile_cached_s"], r["abstraction_s"], r["synthesis_s"],
             r["total_s"], r["paper_total_s"], r["total_s"] / r["paper_total_s"],
             r["peak_rss_mb"], r.get("baseline_rss_mb"), r["estimated_mb"],
             r["paper_ram_gb"] * 1024, r["winning_cells"],
             r["winning_cells_scots"], r["initial_winning"], r["verification"]["summary"]]
            for r in records]
    return split_table(
        f"Abstraction + synthesis, median of {repeats} fresh processes"
        + (" (quick sizes)" if quick else ""),
        ["case", "n", "cells", "inputs", "transitions", "bytes / pair", "bytes / transition",
         "kernel", "compile s (cold cache)", "kernel load s (cached)", "abstraction s",
         "synthesis s", "total s", "paper/SCOTS total s", "ratio", "peak RSS MB",
         "RSS before the work MB",
         "estimate MB (numpy arrays)", "paper/SCOTS MB", "winning cells (with target)",
         "winning cells (SCOTS: without)", "initial wins", "verification"], rows,
        ["case"], CASE_PARTS,
        note="Paper: GAMARA on a 2.4 GHz Xeon (CPU s); scots_*: SCOTS v0.2 measured on a "
             "machine of this kind (fastest of 3 runs; see the SCOTS reference note). Kernel: "
             "compiled = the numba kernel (generic path), table = the translation-invariance "
             "shortcut, numpy = the vectorized path. Compile: first run with empty kernel and "
             "numba caches (not in the abstraction time; full size only, '-' in quick mode); later "
             "runs load the cache. Synthesis: "
             "the compiled kernel. Peak RSS is the whole process: the interpreter with Drake, "
             "numba and the loaded kernels (the column 'RSS before the work') plus "
             "the case's arrays; the estimate is the refuse-first bound of the abstraction's and "
             "the reach game's arrays. Winning cells: the paper's fixed point counts the "
             "target cells, SCOTS's get_size does not. Verification: verify_controller, fine "
             "RK4 of the true dynamics under admissible disturbances (not timed).")


def target_table(records: list[dict], quick: bool) -> Table:
    by_case = {r["case"]: r for r in records}
    rows = []
    vehicle = by_case.get("scots_vehicle_full_rk4")
    if vehicle is not None:
        rows.append(["SCOTS vehicle, generic path: abstraction", vehicle["abstraction_s"],
                     "SCOTS 2.8-3.05 s", vehicle["abstraction_s"] <= 2.8])
        rows.append(["SCOTS vehicle, generic path: abstraction, CPU s of all our threads",
                     vehicle["abstraction_cpu_s"], "SCOTS 2.8-3.05 s (one thread)",
                     vehicle["abstraction_cpu_s"] <= 2.8])
        rows.append(["SCOTS vehicle, generic path: abstraction, numpy kernel (before), same run",
                     vehicle["abstraction_numpy_s"], "-", None])
        rows.append(["SCOTS vehicle: reach synthesis (compiled fixed point)",
                     vehicle["synthesis_s"],
                     "SCOTS 0.19-0.21 s", vehicle["synthesis_s"] <= 0.19])
        rows.append(["SCOTS vehicle: reach synthesis, CPU s of all our threads",
                     vehicle["synthesis_cpu_s"], "SCOTS 0.19-0.21 s (one thread)",
                     vehicle["synthesis_cpu_s"] <= 0.19])
        rows.append(["SCOTS vehicle: reach synthesis, numpy fixed point (before), same run",
                     vehicle["synthesis_numpy_s"], "-", None])
    for name, target in (("double_integrator_4d", TARGETS_4D), ("cartpole_4d", TARGETS_4D),
                         ("car_5d", TARGETS_5D), ("car_5d_lane", TARGETS_5D)):
        r = by_case.get(name)
        if r is None:
            continue
        rows.append([f"{name}: abstraction + reach", r["total_s"], f"<= {target['seconds']} s",
                     None if quick else r["total_s"] <= target["seconds"]])
        rows.append([f"{name}: peak RSS MB", r["peak_rss_mb"], f"<= {target['mb']:.0f} MB",
                     None if quick else r["peak_rss_mb"] <= target["mb"]])
    four = by_case.get("double_integrator_4d")
    if four is not None:
        rows.append(["double_integrator_4d: safety synthesis (compiled), beside reach",
                     four["safety_compiled_s"], f"reach {four['synthesis_s']:.3g} s", None])
        rows.append(["double_integrator_4d: safety synthesis, numpy fixed point, same run",
                     four["safety_numpy_s"], f"{four['safety_numpy_winning']} winning", None])
    return Table("Targets of the compiled path" + (" (quick sizes: not judged)" if quick else ""),
                 ["quantity", "ours", "target / reference", "met"], rows,
                 note="Timings on a shared 2-core machine (records: load_average_1min): compare "
                      "ratios within one run. SCOTS was timed on a quiet machine, one thread.")


def size_table(records: list[dict], quick: bool) -> Table:
    """The controller of every case: list form, dense window tables, encoded, C header."""
    rows = []
    for r in records:
        s = r["controller_sizes"]
        rows.append([r["case"], s["winning_cells"], s["window_cells"], s["list_bytes"],
                     s["dense_bytes"], s["compact_bytes"], s["list_bytes"] / s["compact_bytes"],
                     f"{s['symbol_encoding']} {s['symbol_dtype']} ({s['symbol_runs']})",
                     f"{s['value_encoding']} {s['value_dtype']} ({s['value_runs']})",
                     s["c_header_bytes"]])
    return Table("Controller sizes: list form, dense window, compact tables, C header"
                 + (" (quick sizes)" if quick else ""),
                 ["case", "winning cells", "window cells", "list bytes", "dense window bytes",
                  "compact bytes", "list / compact", "input symbols: encoding dtype (entries)",
                  "values: encoding dtype (entries)", "C header bytes"], rows,
                 note="List form: what a Controller file stores per winning cell (flat index, "
                      "value and input index as int32, the allowed inputs bit-packed). Dense "
                      "window: one input symbol and one value per cell of the winning cells' "
                      "bounding box, each in its smallest unsigned dtype. Compact: each table "
                      "dense or run-length encoded, whichever is smaller (entries: cells or "
                      "runs). The controller is determinized first (least worst-case successor "
                      "value, then least |u|^2, then lowest index). C header: the text of "
                      "systems.abcd.c_export (tables, grid, lookup function).")
