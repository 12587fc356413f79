"""A case the paper does not have: a damped rotor with a periodic angle, its games, cached.

theta' = omega, omega' = -0.5 omega + u + w (|u| <= 1, |w| <= 0.02 on omega), theta in
[-pi, pi) periodic (or not: the sequence task), omega in [-1.5, 1.5]; reach(-avoid) a box
around the rest state past an obstacle, reach-and-stay a wider box, safety away from the
obstacle; a sequence and a recurrence over two regions at rest (``rotor_product_controller``).
Built once per process (module-level plant callables, so it pickles for the Monte-Carlo
workers).
"""

from functools import lru_cache

import numpy as np

from systems.abcd import (
    AbstractionOptions,
    Controller,
    PlantAbstractionOptions,
    ProductController,
    Region,
    SynthesisOptions,
    UniformGrid,
    abstract_plant,
    recurrence,
    sequence,
    solve_reach,
    solve_reach_stay,
    solve_safe,
    solve_specification,
)
from systems.box import Box
from systems.plants.plant import Plant

DISTURBANCE = np.array([0.0, 0.02])
TAU = 0.25
GROWTH = np.array([[0.0, 1.0], [0.0, -0.5]])
TARGET = Box([-0.3, -0.3], [0.3, 0.3])
STAY_TARGET = Box([-0.6, -0.4], [0.6, 0.4])
OBSTACLE = Box([1.5, -0.2], [1.9, 1.5])
SAFE = Box([-4.0, -1.2], [4.0, 1.2])


def _field(x, u):
    return [x[1] + 0.0 * x[0], -0.5 * x[1] + u[0]]


def _growth(u, box):
    return GROWTH


def rotor_plant() -> Plant:
    return Plant("damped_rotor", _field, ("theta", "omega"), ("torque",), Box([-1.0], [1.0]),
                 growth_bound=_growth)


@lru_cache(maxsize=2)
def rotor_abstraction(periodic: bool = True):
    """(plant, grid, abstraction, target mask, avoid mask); ``periodic``: the angle wraps."""
    plant = rotor_plant()
    grid = UniformGrid.from_counts(Box([-np.pi, -1.5], [np.pi, 1.5]), [48, 30],
                                   periodic=(periodic, False))
    inputs = UniformGrid.from_box(plant.input_box, [0.25])
    options = PlantAbstractionOptions(AbstractionOptions(tau=TAU, substeps=5),
                                      disturbance_bound=DISTURBANCE)
    a = abstract_plant(plant, grid, inputs, options)
    return plant, grid, a, grid.cells_inside(TARGET), grid.cells_meeting(OBSTACLE)


@lru_cache(maxsize=8)
def rotor_controller(specification: str, input_cost: bool = False) -> Controller:
    """The rotor's controller of ``specification`` ("reach_avoid", "reach_avoid_stay",
    "safe"); ``input_cost``: the synthesis breaks ties by |u|^2 (else by index)."""
    _, grid, a, target, avoid = rotor_abstraction()
    options = SynthesisOptions(input_cost=np.sum(a.inputs**2, axis=1) if input_cost else None)
    if specification == "reach_avoid":
        result = solve_reach(a, target, avoid=avoid, options=options)
    elif specification == "reach_avoid_stay":
        result = solve_reach_stay(a, grid.cells_inside(STAY_TARGET), avoid=avoid,
                                  options=options)
    else:
        result = solve_safe(a, ~avoid & grid.cells_inside(SAFE), options=options)
    return Controller.from_synthesis(a, result)


def random_states(grid, count, rng):
    """States over three times the grid's box, cell edges and centres, and non-finite ones."""
    box = grid.covered_box
    width = box.upper - box.lower
    spread = rng.uniform(box.lower - width, box.upper + width, size=(count, grid.dim))
    k = rng.integers(-2, grid.counts + 2, size=(count // 4, grid.dim))
    edges = grid.origin + (k + 0.5) * grid.eta
    centres = grid.origin + k * grid.eta
    odd = np.zeros((5 * grid.dim, grid.dim))
    for j in range(grid.dim):  # each component in turn: NaN, +-inf, +-1e300
        odd[5 * j:5 * j + 5, j] = [np.nan, np.inf, -np.inf, 1e300, -1e300]
    return np.vstack([spread, edges, centres, odd])


SEEK_A = Region("A", (Box([np.pi / 3 - 0.3, -0.3], [np.pi / 3 + 0.3, 0.3]),))
SEEK_B = Region("B", (Box([-np.pi / 3 - 0.3, -0.3], [-np.pi / 3 + 0.3, 0.3]),))
"""Four angle cells wide each (a post spans three): at rest around +-pi/3."""
OBSTACLE_REGION = Region("O", (OBSTACLE,), cover="meeting")


@lru_cache(maxsize=4)
def rotor_product_controller(condition: str, input_cost: bool = False) -> ProductController:
    """The rotor visiting A then B (``"co_safe"``, a sequence) or A and B for ever
    (``"buchi"``, a recurrence), avoiding the obstacle. The sequence runs on the grid whose
    angle does not wrap (``verify_specification`` reads the regions' boxes on the unwrapped
    state, so a run that wraps around would miss them), the recurrence on the periodic one
    (on the other, no state wins it)."""
    _, _, a, _, _ = rotor_abstraction(periodic=condition == "buchi")
    builder = sequence if condition == "co_safe" else recurrence
    options = SynthesisOptions(input_cost=np.sum(a.inputs**2, axis=1) if input_cost else None)
    result = solve_specification(a, builder([SEEK_A, SEEK_B], avoid=[OBSTACLE_REGION]), options)
    return ProductController.from_synthesis(a, result)
