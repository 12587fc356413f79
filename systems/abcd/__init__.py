"""Abstraction-based control design (paper chapter 4), SCOTS v0.2 style, numpy + numba.

grid (X2, U2) -> growth_bound (beta) + successor (phi) -> abstraction (F2, Algorithm 4;
abstraction_chunk: one block of cells; posts: SCOTS's recipe and the translation-invariance table;
distribute: chunks on any concurrent.futures.Executor; between_samples for guarantees on
[0, tau]; plant_abstraction: F2 of a Plant) -> synthesis (reach / reach-avoid /
reach-and-stay / safe; two_layer: a coarse grid, then a nested fine grid where needed) ->
controller (plain data) -> lookup_controller (Drake LeafSystem);
determinize (one input per cell, or product state, by a documented rule) ->
compact_controller, compact_product_controller (cell_table: dense or run-length tables; the
automaton as label classes) -> c_export (a self-contained C header);
specification (automata over named regions: sequences, co-safe DFAs, recurrence) ->
product_synthesis (the product game, kernels.product_game) -> product_controller (C2(q, x2))
-> product_lookup_controller (the LeafSystem keeping q as discrete state); specification_check
and verify_specification check the specification itself on sampled runs of the true system;
verify checks a controller independently by fine simulation. tube builds GAMARA's workspace
around a reference; cells, region and memory keep every array proportional to the domain
and refuse what does not fit before allocating it.

Subpackages: kernels (the compiled kernel of Algorithm 4, the compiled and numpy fixed
points, numba's threading layer) and diagnostics (why a synthesis wins too little, and the
measured effect of a suggested change). Files: the saved types own ``save``/``load``;
abstraction_file, controller_file, compact_controller_file and
compact_product_controller_file read and write their checked ``.npz`` arrays (file_fields: the
fields they share).
"""

import systems.abcd.kernels.numba_threads  # noqa: F401 - numba's threading layer first
from systems.abcd.abstraction import (
    Abstraction,
    AbstractionOptions,
    check_abstraction_size,
    compute_abstraction,
)
from systems.abcd.c_export import c_header, write_c_header
from systems.abcd.compact_controller import CompactController
from systems.abcd.compact_product_controller import CompactProductController
from systems.abcd.controller import Controller
from systems.abcd.determinize import determinize, determinize_product
from systems.abcd.diagnostics.diagnosis import (
    DiagnosticsOptions,
    SynthesisDiagnostics,
    diagnose_synthesis,
)
from systems.abcd.diagnostics.tuning import TuningProblem, measure_suggestion
from systems.abcd.grid import UniformGrid
from systems.abcd.growth_bound import GrowthBound, expm
from systems.abcd.lookup_controller import LookupController, LookupControllerOptions
from systems.abcd.plant_abstraction import PlantAbstractionOptions, abstract_plant
from systems.abcd.product_controller import ProductController
from systems.abcd.product_lookup_controller import ProductLookupController
from systems.abcd.product_synthesis import ProductSynthesisResult, solve_specification
from systems.abcd.specification import (
    ANY,
    Automaton,
    Region,
    Specification,
    co_safe,
    recurrence,
    sequence,
)
from systems.abcd.specification_check import RunCheck, check_run
from systems.abcd.synthesis import (
    SPECIFICATIONS,
    SynthesisOptions,
    SynthesisResult,
    solve_reach,
    solve_reach_stay,
    solve_safe,
)
from systems.abcd.tube import Tube, TubeOptions, build_tube
from systems.abcd.two_layer import TwoLayerProblem, TwoLayerResult, refine_grid, solve_two_layer
from systems.abcd.verify import VerificationOptions, VerificationResult, verify_controller
from systems.abcd.verify_specification import (
    SpecificationVerification,
    SpecificationVerificationOptions,
    verify_specification,
)

__all__ = [
    "ANY",
    "SPECIFICATIONS",
    "Abstraction",
    "AbstractionOptions",
    "Automaton",
    "CompactController",
    "CompactProductController",
    "Controller",
    "DiagnosticsOptions",
    "GrowthBound",
    "LookupController",
    "LookupControllerOptions",
    "PlantAbstractionOptions",
    "ProductController",
    "ProductLookupController",
    "ProductSynthesisResult",
    "Region",
    "RunCheck",
    "Specification",
    "SpecificationVerification",
    "SpecificationVerificationOptions",
    "SynthesisOptions",
    "SynthesisDiagnostics",
    "SynthesisResult",
    "Tube",
    "TubeOptions",
    "TuningProblem",
    "TwoLayerProblem",
    "TwoLayerResult",
    "UniformGrid",
    "VerificationOptions",
    "VerificationResult",
    "abstract_plant",
    "build_tube",
    "c_header",
    "check_abstraction_size",
    "check_run",
    "co_safe",
    "compute_abstraction",
    "determinize",
    "determinize_product",
    "diagnose_synthesis",
    "expm",
    "measure_suggestion",
    "recurrence",
    "refine_grid",
    "sequence",
    "solve_reach",
    "solve_reach_stay",
    "solve_safe",
    "solve_specification",
    "solve_two_layer",
    "verify_controller",
    "verify_specification",
    "write_c_header",
]
