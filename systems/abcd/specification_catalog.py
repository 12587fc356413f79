r"""The specification cases beyond reach-avoid, defined once for the study and the benchmark.

- ``vehicle_sequence``: SCOTS v0.2's vehicle (``catalog``'s ``scots_vehicle`` grid,
  inputs, tau and obstacles) must first visit a waypoint in the middle of its maze,
  ``VEHICLE_WAYPOINT`` (a 0.7 m square in the corridor 3.6 <= x <= 4.6), then SCOTS's
  target, avoiding the 15 obstacles throughout: ``sequence([waypoint, target])``.
- ``vehicle_sequence_reversed``: the same regions in the other order (the target
  first). The maze's corridors are 1 m wide and the target sits in a dead end, so the
  vehicle cannot come back out at this resolution: no state wins -- the order matters.
- ``unicycle_patrol``: the paper's unicycle (|v|, |omega| <= 2.4) on the 4 m x 4 m
  floor [0, 4]^2 (heading periodic, 24 cells) around a 1 m square obstacle in the
  middle must visit the corners ``PATROL_A`` and ``PATROL_B`` infinitely often under
  |w_i| <= ``PATROL_DISTURBANCE``: ``recurrence([A, B], avoid=[obstacle])``.

Each case also names its plain reach-avoid counterpart (``baseline_target``), so a
benchmark can set the product synthesis beside the plain one on the same abstraction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from systems.abcd.abstraction import AbstractionOptions
from systems.abcd.catalog import setup_case
from systems.abcd.grid import UniformGrid
from systems.abcd.plant_abstraction import PlantAbstractionOptions
from systems.abcd.specification import Region, Specification, recurrence, sequence
from systems.box import Box
from systems.errors import ParameterError
from systems.plants.scots_vehicle import SCOTS_VEHICLE_OBSTACLES, SCOTS_VEHICLE_TARGET
from systems.plants.unicycle import Unicycle

SPECIFICATION_CASES = ("vehicle_sequence", "vehicle_sequence_reversed", "unicycle_patrol")
"""Every case of this catalog."""

VEHICLE_WAYPOINT = Box([3.75, 4.65, -np.inf], [4.45, 5.35, np.inf])
"""The vehicle's first region: a 0.7 m square in the corridor between the walls at x = 3.6
and x = 4.6 (any heading)."""

VEHICLE_START = np.array([0.6, 0.6, 0.0])
"""SCOTS's initial state of the vehicle."""

PATROL_A = Box([0.3, 0.3, -np.inf], [1.1, 1.1, np.inf])
PATROL_B = Box([2.9, 2.9, -np.inf], [3.7, 3.7, np.inf])
PATROL_OBSTACLE = Box([1.5, 1.5, -np.inf], [2.5, 2.5, np.inf])
PATROL_FLOOR = Box([0.0, 0.0, -np.pi], [4.0, 4.0, np.pi])
PATROL_DISTURBANCE = np.array([0.02, 0.02, 0.02])
"""|w_i| of the patrol (m/s, m/s, rad/s)."""

PATROL_START = np.array([0.7, 3.3, 0.0])


@dataclass(frozen=True)
class SpecificationCase:
    """A plant, its abstraction's grid and options, a specification and where to start.

    ``baseline_target`` and ``avoid`` (bool masks over ``grid``) are the plain reach-avoid
    counterpart's target and avoid set.
    """

    name: str
    plant: object
    grid: UniformGrid
    input_grid: UniformGrid
    options: PlantAbstractionOptions
    specification: Specification
    initial_state: np.ndarray
    baseline_target: np.ndarray
    avoid: np.ndarray
    disturbance: np.ndarray | None
    obstacles: tuple
    note: str = ""


def vehicle_obstacles() -> tuple[Box, ...]:
    """SCOTS's 15 obstacles as boxes of the state space (any heading)."""
    return tuple(Box([x_lo, y_lo, -np.inf], [x_hi, y_hi, np.inf])
                 for x_lo, x_hi, y_lo, y_hi in SCOTS_VEHICLE_OBSTACLES)


def setup_specification_case(name: str, quick: bool = False) -> SpecificationCase:
    """The case ``name`` of ``SPECIFICATION_CASES``; ``quick`` changes nothing of the vehicle
    (its quick grid of ``catalog`` wins too little even for plain reach-avoid)."""
    if name in ("vehicle_sequence", "vehicle_sequence_reversed"):
        return _vehicle(name)
    if name == "unicycle_patrol":
        return _patrol()
    raise ParameterError(f"setup_specification_case: unknown case {name!r}; one of "
                         f"{SPECIFICATION_CASES}")


def _vehicle(name: str) -> SpecificationCase:
    base = setup_case("scots_vehicle", quick=False)
    obstacles = vehicle_obstacles()
    avoid = Region("obstacles", obstacles, cover="meeting")
    waypoint = Region("waypoint", (VEHICLE_WAYPOINT,))
    target = Region("target", (SCOTS_VEHICLE_TARGET,))
    order = [waypoint, target] if name == "vehicle_sequence" else [target, waypoint]
    spec = sequence(order, avoid=[avoid])
    return SpecificationCase(name, base.plant, base.grid, base.input_grid, base.options, spec,
                             VEHICLE_START.copy(), base.target, avoid.cell_mask(base.grid),
                             None, obstacles, note=f"SCOTS vehicle: {spec.description}")


def _patrol() -> SpecificationCase:
    plant = Unicycle(input_limit=2.4)
    headings = 24
    grid = UniformGrid.from_box(PATROL_FLOOR, [0.2, 0.2, 2 * np.pi / headings],
                                periodic=(False, False, True))
    inputs = UniformGrid.from_box(plant.input_box, [0.8, 0.8])
    options = PlantAbstractionOptions(AbstractionOptions(tau=0.3, substeps=10),
                                      disturbance_bound=PATROL_DISTURBANCE)
    obstacle = Region("obstacle", (PATROL_OBSTACLE,), cover="meeting")
    spec = recurrence([Region("A", (PATROL_A,)), Region("B", (PATROL_B,))], avoid=[obstacle])
    return SpecificationCase("unicycle_patrol", plant, grid, inputs, options, spec,
                             PATROL_START.copy(), grid.cells_inside(PATROL_B),
                             obstacle.cell_mask(grid), PATROL_DISTURBANCE.copy(),
                             (PATROL_OBSTACLE,), note=f"unicycle: {spec.description}")
