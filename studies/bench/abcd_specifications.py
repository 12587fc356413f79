"""The specification cases of ``bench_abcd``: product synthesis beside plain reach-avoid.

For each case of ``systems.abcd.specification_catalog`` the abstraction is built once
(in this process), then the product synthesis (``solve_specification``) and its plain
reach-avoid counterpart on the same abstraction (``solve_reach`` of the case's
``baseline_target`` avoiding its obstacles) are timed ``repeats`` times each,
alternating, and their medians and ratio reported, with the controllers' sizes (the
bytes of their tables; the product one also compactly encoded,
``CompactProductController``), the winning counts and, for the winning cases, the
independent check of the specification (``verify_specification``, not timed).
"""

from __future__ import annotations

import time

import numpy as np

from studies.harness.results import Table
from systems.abcd import (
    CompactProductController,
    Controller,
    ProductController,
    SpecificationVerificationOptions,
    abstract_plant,
    solve_reach,
    solve_specification,
    verify_specification,
)
from systems.abcd.specification_catalog import SPECIFICATION_CASES, setup_specification_case

VERIFY_RUNS = {True: 4, False: 40}
VERIFY_OPTIONS = SpecificationVerificationOptions(substeps=4, tolerance_cells=1e-4)


def specification_case_names(quick: bool) -> tuple[str, ...]:
    """Every specification case (the quick run, which the main job runs, skips the reversed
    vehicle sequence: it only shows that nothing wins)."""
    return tuple(n for n in SPECIFICATION_CASES
                 if not (quick and n == "vehicle_sequence_reversed"))


def tables_bytes(controller) -> int:
    """Bytes of a controller's tables: cells, values, inputs (and the automaton successors)."""
    arrays = [controller.cells, controller.value, controller.input_index]
    if isinstance(controller, ProductController):
        arrays.append(controller.next_state)
    return int(sum(a.nbytes for a in arrays))


def compact_record(controller: ProductController, rng: np.random.Generator,
                   states: int = 2000) -> dict:
    """The compact tables' bytes and whether they answer (q, x) as ``controller`` does on
    ``states`` random states of the grid's box and random automaton states."""
    compact = CompactProductController.from_controller(controller)
    box = controller.grid.covered_box
    points = rng.uniform(box.lower, box.upper, size=(states, controller.grid.dim))
    q = rng.integers(-1, controller.num_states, size=states)
    same = np.array_equal(compact.advance(q, points), controller.advance(q, points)) and all(
        np.array_equal(e, g, equal_nan=True)
        for e, g in zip(controller.lookup(points, q), compact.lookup(points, q), strict=True))
    return {"bytes": compact.nbytes, "same": bool(same), "states": states}


def specification_record(name: str, quick: bool, repeats: int, seed: int) -> dict:
    """One case: medians of ``repeats`` alternating product and plain syntheses, sizes, check."""
    case = setup_specification_case(name, quick)
    start = time.perf_counter()
    a = abstract_plant(case.plant, case.grid, case.input_grid, case.options, avoid=case.avoid)
    abstraction_s = time.perf_counter() - start
    product_s, plain_s = [], []
    for _ in range(repeats):
        product = solve_specification(a, case.specification)
        product_s.append(product.seconds)
        plain = solve_reach(a, case.baseline_target, avoid=case.avoid)
        plain_s.append(plain.seconds)
    plain_controller = Controller.from_synthesis(a, plain)
    record = {"case": name, "specification": case.specification.description,
              "automaton_states": case.specification.num_states, "cells": a.num_cells,
              "inputs": a.num_inputs, "abstraction_s": abstraction_s,
              "product_synthesis_s": float(np.median(product_s)), "product_synthesis_s_all":
              product_s, "plain_synthesis_s": float(np.median(plain_s)),
              "plain_synthesis_s_all": plain_s, "product_iterations": product.iterations,
              "winning_product_states": product.num_winning,
              "winning_initial_cells": product.num_initial_winning,
              "plain_winning_cells": plain.num_winning,
              "plain_controller_bytes": tables_bytes(plain_controller), "repeats": repeats}
    record["ratio"] = record["product_synthesis_s"] / record["plain_synthesis_s"]
    if product.num_initial_winning:
        controller = ProductController.from_synthesis(a, product)
        record["product_controller_bytes"] = tables_bytes(controller)
        record["product_compact"] = compact_record(controller, np.random.default_rng(seed))
        check = verify_specification(case.plant, controller, case.specification,
                                     VERIFY_RUNS[quick], case.disturbance,
                                     rng=np.random.default_rng(seed), options=VERIFY_OPTIONS)
        record["verification"] = {"passed": check.passed, "summary": check.summary()}
    else:
        record["product_controller_bytes"] = 0
        record["product_compact"] = {"bytes": 0, "same": True}
        record["verification"] = {"passed": True, "summary": "no initial state wins"}
    return record


def specification_table(records: list[dict], repeats: int) -> Table:
    rows = [[r["case"], r["automaton_states"], r["cells"], r["winning_initial_cells"],
             r["product_synthesis_s"], r["plain_synthesis_s"], r["ratio"],
             r["product_controller_bytes"] / 1e3, r["plain_controller_bytes"] / 1e3,
             r["verification"]["summary"]] for r in records]
    return Table(
        f"Specifications beyond reach-avoid: synthesis time (median of {repeats}) and "
        "controller size beside plain reach-avoid on the same abstraction",
        ["case", "automaton states", "cells", "winning initial cells", "product synthesis s",
         "plain reach-avoid s", "ratio", "product controller kB", "plain controller kB",
         "independent check"], rows,
        note="Product and plain syntheses alternate in one process. Controller kB: the bytes "
             "of its tables (cells, values, inputs; the product one also the automaton "
             "successor per automaton state and cell). Plain reach-avoid reaches the "
             "vehicle's target (the patrol's region B).")


def specification_size_table(records: list[dict]) -> Table:
    """The product controllers' bytes as tables and compactly encoded (the winning cases)."""
    rows = [[r["case"], r["automaton_states"], r["product_controller_bytes"],
             r["product_compact"]["bytes"],
             r["product_controller_bytes"] / r["product_compact"]["bytes"],
             r["product_compact"]["same"]] for r in records if r["product_compact"]["bytes"]]
    return Table("Specification controllers compactly encoded",
                 ["case", "automaton states", "product controller bytes", "compact bytes",
                  "ratio", "compact answers as the controller"], rows,
                 note="Compact: CompactProductController (the label classes of the cells, the "
                      "automaton's table over them, the input symbols and values of every "
                      "automaton state, each dense or run-length in its smallest dtype); it "
                      "answers start, advance and lookup as the ProductController on random "
                      "states and automaton states.")
