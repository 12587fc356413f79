"""Abstraction-based control design (paper chapter 4), SCOTS v0.2 style, numpy + numba.

grid (X2, U2) -> growth_bound (beta) + successor (phi) -> abstraction (F2, Algorithm 4;
chunk: one block of cells; posts: SCOTS's recipe and the translation-invariance table;
kernel: the compiled generic path, the plant's f compiled in; distribute: chunks on any
concurrent.futures.Executor; between_samples for guarantees on [0, tau]) -> synthesis
(reach / reach-avoid / reach-and-stay / safe; engines compiled_game + game_kernel and
numpy_game) -> controller (plain data; files: checked .npz) -> lookup_controller (Drake
LeafSystem); verify checks a controller independently by fine simulation; diagnostics says
why a synthesis wins too little and tuning measures a suggested change. tube builds
GAMARA's workspace around a reference; cells, region and memory keep every array proportional
to the domain and refuse what does not fit before allocating it; threads sets numba's
threading layer.
"""

import systems.abcd.kernels.numba_threads  # noqa: F401 - numba's threading layer, before any kernel runs
from systems.abcd.abstraction import (
    Abstraction,
    AbstractionOptions,
    check_abstraction_size,
    compute_abstraction,
)
from systems.abcd.controller import Controller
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
from systems.abcd.synthesis import (
    SPECIFICATIONS,
    SynthesisOptions,
    SynthesisResult,
    solve_reach,
    solve_reach_stay,
    solve_safe,
)
from systems.abcd.tube import Tube, TubeOptions, build_tube
from systems.abcd.verify import VerificationOptions, VerificationResult, verify_controller

__all__ = [
    "SPECIFICATIONS",
    "Abstraction",
    "AbstractionOptions",
    "Controller",
    "DiagnosticsOptions",
    "GrowthBound",
    "LookupController",
    "LookupControllerOptions",
    "PlantAbstractionOptions",
    "SynthesisOptions",
    "SynthesisDiagnostics",
    "SynthesisResult",
    "Tube",
    "TubeOptions",
    "TuningProblem",
    "UniformGrid",
    "VerificationOptions",
    "VerificationResult",
    "abstract_plant",
    "build_tube",
    "check_abstraction_size",
    "compute_abstraction",
    "diagnose_synthesis",
    "expm",
    "measure_suggestion",
    "solve_reach",
    "solve_reach_stay",
    "solve_safe",
    "verify_controller",
]
