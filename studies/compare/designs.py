"""Each design of the comparison: its time, its memory, its stored size (ABCD in a fresh process).

``python -m studies.compare.designs --case NAME --controller C --record PATH --out PATH
[--reference PATH] [--quick] [--seed S]`` builds the case (``studies.compare.cases``; with the
reference the parent solved and saved, for the cases that solve one), designs controller C
(an LQR variant or an ABCD variant), saves it to ``--out`` (a tracker or a
controller ``.npz``) and writes a JSON record: design time, the process's peak
resident memory before and after the design (VmHWM: the interpreter, Drake
and the case's set-up come before), the stored file's size, and for ABCD the
abstraction's counts, ``verify_controller``'s independent check and the
synthesis diagnostics (``systems.abcd.diagnostics``) with the measured effect
of the binding suggestion where it is cheap (``systems.abcd.diagnostics.tuning``; after
the peak is read, so it does not count). The study runs its ABCD designs so; its LQR designs
(Riccati solves) run in the study's own process through :func:`lqr_record`, which then
records the resident memory the design adds instead of a peak.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from studies.compare.cases import comparison_case
from studies.compare.lqr import design_lqr
from studies.harness.child_process import run_python
from studies.harness.config import DEFAULT_SEED
from studies.harness.metadata import peak_rss_mb, resident_mb
from systems.abcd import (
    Controller,
    SynthesisOptions,
    abstract_plant,
    solve_reach,
    verify_controller,
)
from systems.abcd.diagnostics.diagnosis import diagnose_synthesis
from systems.abcd.diagnostics.tuning import TuningProblem, measure_suggestion
from systems.errors import ParameterError
from systems.process_pools import preload
from systems.trajopt import Reference

DESIGN_MODULE = "studies.compare.designs"
"""What ``run_design_in_subprocess`` runs with ``python -m``."""
preload((DESIGN_MODULE,))  # the fork server imports it, so each design's child starts at once

VERIFY_SAMPLES = {True: 300, False: 2000}
"""Points ``verify_controller`` checks per ABCD design (quick, full)."""


def design_record(case_name: str, controller: str, quick: bool, out: Path,
                  seed: int = DEFAULT_SEED, reference_path: Path | None = None) -> dict:
    """Design one controller of one case (this process), save it to ``out``, return its record.

    ``reference_path``: the case's saved reference (``SOLVED_REFERENCE_CASES``), or None.
    """
    reference = None
    if reference_path is not None:
        reference = Reference.load(reference_path)
    case = comparison_case(case_name, quick, reference)
    if case.abcd_variant(controller) is not None:
        return _abcd_record(case, controller, quick, out, seed)
    return lqr_record(case, controller, out)


def lqr_record(case, controller: str, out: Path, fresh_process: bool = True) -> dict:
    """Design the LQR variant ``controller`` of ``case``, save it to ``out``, return its record.

    ``fresh_process``: this process does nothing else (``run_design_in_subprocess``'s child),
    so its peak resident memory (VmHWM, MB) before and after is the design's. In the study's
    own process (False) that peak is the study's: ``peak_rss_mb`` is then None and the record
    holds the resident memory (VmRSS, MB) before and after the design instead.
    """
    variants = {v.name: v for v in case.lqr_variants}
    if controller not in variants:
        raise ParameterError(f"unknown controller {controller!r} for {case.name}; controllers "
                             f"are {case.controllers}")
    memory = peak_rss_mb if fresh_process else resident_mb
    before = memory()
    design = design_lqr(case, variants[controller])
    after = memory()
    path = design.tracker.save(out)
    return {"case": case.name, "controller": controller, "design_s": design.design_s,
            "rss_before_mb": before, "peak_rss_mb": after if fresh_process else None,
            "rss_after_mb": after, "fresh_process": fresh_process,
            "stored_bytes": path.stat().st_size, "note": design.note}


def _abcd_record(case, variant: str, quick: bool, out: Path, seed: int) -> dict:
    setup = case.abcd_setup(variant)
    before = peak_rss_mb()
    start = time.perf_counter()
    abstraction = abstract_plant(setup.plant, setup.grid, setup.input_grid, setup.options,
                                 domain=setup.domain)
    abstraction_s = time.perf_counter() - start
    least_effort = SynthesisOptions(input_cost=np.sum(abstraction.inputs**2, axis=1))
    result = solve_reach(abstraction, setup.target, options=least_effort)
    design_s = time.perf_counter() - start
    peak = peak_rss_mb()
    controller = Controller.from_synthesis(abstraction, result)
    path = controller.save(out)
    value = int(controller.lookup(setup.initial_state[None, :])[2][0])
    return {"case": case.name, "controller": variant, "design_s": design_s,
            "abstraction_s": abstraction_s, "synthesis_s": design_s - abstraction_s,
            "rss_before_mb": before, "peak_rss_mb": peak, "stored_bytes": path.stat().st_size,
            "abstraction_mb": abstraction.storage_bytes / 2**20, "cells": abstraction.num_cells,
            "inputs": abstraction.num_inputs, "transitions": abstraction.num_transitions,
            "winning": result.num_winning, "goal": result.num_goal, "initial_value": value,
            "initial_wins": value >= 0, "verification": _verify(setup, abstraction, controller,
                                                                 quick, seed),
            "diagnostics": _diagnostics(case, setup, abstraction, result),
            "note": setup.note}


def _verify(setup, abstraction, controller, quick: bool, seed: int) -> dict:
    if not np.any(controller.value > 0):
        return {"samples": 0, "violations": 0, "summary": "nothing to verify (no cell needs an "
                "input)"}
    v = verify_controller(setup.plant, abstraction, controller, samples=VERIFY_SAMPLES[quick],
                          disturbance=setup.options.disturbance_bound,
                          rng=np.random.default_rng([seed, 7]))
    return {"samples": v.checked, "violations": v.violations, "summary": v.summary(),
            "between_samples_violations": v.between_samples_violations}


def _diagnostics(case, setup, abstraction, result) -> dict:
    diagnostics = diagnose_synthesis(abstraction, result, initial_state=setup.initial_state,
                                     tube=setup.tube, reference=setup.reference,
                                     disturbance_bound=setup.options.disturbance_bound)
    binding = [s for s in diagnostics.suggestions if s.binding]
    if binding:
        problem = TuningProblem.from_tube(setup.plant, setup.tube, setup.reference,
                                          setup.input_grid, setup.options, setup.initial_state)
        diagnostics = diagnostics.with_measured([measure_suggestion(problem, binding[0])])
    tube = diagnostics.tube
    return {"binding": diagnostics.binding,
            "binding_proposed": list(binding[0].proposed) if binding else None,
            "messages": list(diagnostics.messages),
            "suggestions": [s.describe() for s in diagnostics.suggestions],
            "measured": [e.describe() for e in diagnostics.measured],
            "layers": diagnostics.layers, "winning_fraction": diagnostics.winning_fraction,
            "tube_connected": None if tube is None else tube.connected,
            "tube_gaps": None if tube is None else tube.gaps,
            "reference_outside": None if tube is None else tube.reference_outside}


def run_design_in_subprocess(case_name: str, controller: str, quick: bool, directory: Path,
                             seed: int = DEFAULT_SEED,
                             reference_path: Path | None = None) -> tuple[dict, Path]:
    """``design_record`` in a fresh interpreter (peak memory of this design alone)."""
    directory.mkdir(parents=True, exist_ok=True)
    record_path = directory / f"{case_name}_{controller}_record.json"
    out = directory / f"{case_name}_{controller}.npz"
    command = ["-m", DESIGN_MODULE, "--case", case_name,
               "--controller", controller, "--record", str(record_path), "--out", str(out),
               "--seed", str(int(seed))] + (["--quick"] if quick else [])
    if reference_path is not None:
        command += ["--reference", str(reference_path)]
    completed = run_python(command)  # dies with this process
    if completed.returncode != 0:
        raise RuntimeError(f"design {case_name}/{controller} failed:\n{completed.stderr[-4000:]}")
    return json.loads(record_path.read_text()), out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m studies.compare.designs",
                                     description="one design of the comparison, in this process")
    parser.add_argument("--case", required=True)
    parser.add_argument("--controller", required=True)
    parser.add_argument("--record", type=Path, required=True)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--reference", type=Path, default=None)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED)
    args = parser.parse_args(argv)
    record = design_record(args.case, args.controller, args.quick, args.out, args.seed,
                           args.reference)
    args.record.write_text(json.dumps(record, default=_json_default))
    return 0


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serializable: {type(value)}")


if __name__ == "__main__":
    raise SystemExit(main())
