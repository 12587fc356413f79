"""Abstraction-based control design (paper chapter 4), SCOTS v0.2 style, numpy core.

grid (X2, U2) -> growth_bound (beta) + successor (phi) -> abstraction (F2, Algorithm 4)
-> synthesis (reach / reach-avoid / safe) -> controller (plain data) -> lookup_controller
(Drake LeafSystem). tube builds GAMARA's workspace around a reference.
"""

from systems.abcd.abstraction import Abstraction, AbstractionOptions, compute_abstraction
from systems.abcd.controller import Controller
from systems.abcd.grid import UniformGrid
from systems.abcd.growth_bound import GrowthBound, expm
from systems.abcd.lookup_controller import LookupController, LookupControllerOptions
from systems.abcd.plant_abstraction import PlantAbstractionOptions, abstract_plant
from systems.abcd.synthesis import SynthesisOptions, SynthesisResult, solve_reach, solve_safe
from systems.abcd.tube import Tube, TubeOptions, build_tube

__all__ = [
    "Abstraction",
    "AbstractionOptions",
    "Controller",
    "GrowthBound",
    "LookupController",
    "LookupControllerOptions",
    "PlantAbstractionOptions",
    "SynthesisOptions",
    "SynthesisResult",
    "Tube",
    "TubeOptions",
    "UniformGrid",
    "abstract_plant",
    "build_tube",
    "compute_abstraction",
    "expm",
    "solve_reach",
    "solve_safe",
]
