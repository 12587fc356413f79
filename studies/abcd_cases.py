r"""Abstraction cases past three dimensions, on the generic (compiled) path.

- ``double_integrator_4d``: a double integrator in the plane with linear drag
  on each velocity, p' = v, v' = -c v + a + w, |a_i| <= 1, |w| <= W on the
  velocities; reach-avoid: from the lower left to a box at the upper right
  around a disc obstacle. Its L(u) is the Jacobian itself (constant):
  L = [[0, I], [0, -c I]].
- ``car_5d``: the kinematic car with speed and steering as states,
  x' = v cos(theta), y' = v sin(theta), theta' = v tan(delta) / l, v' = a,
  delta' = omega (inputs a, omega), in a corridor with two obstacles
  (a slalom); L(u) derived by interval arithmetic on the symbolic Jacobian.
- ``cartpole_4d``: the cart-pole of Drake's ``cart_pole.sdf``
  (``Plant.from_multibody``), around the upright pole, |F| <= 40 N; reach
  a small box around the upright with the derived L(u).

Every case is translation-invariant in its positions (f does not depend on
them), so the invariance shortcut would apply; the cases switch it off, to
measure the generic path a plant without that structure takes
(``use_translation_invariance=False``).
"""

from __future__ import annotations

import numpy as np

from systems.box import Box

DRAG = 0.5
"""c of the double integrator, 1/s."""

DISTURBANCE_4D = np.array([0.0, 0.0, 0.02, 0.02])
"""W of the 4-D case: on the velocities."""

OBSTACLE_4D = (np.array([5.0, 5.0]), 1.5)
"""Disc obstacle of the 4-D case: centre, radius (m)."""

CAR_LENGTH = 2.0
"""l of the 5-D car (m)."""

CAR_TAU = 0.3
"""Sampling time of the 5-D car (s)."""

CAR_OBSTACLES = (Box([3.5, 0.0], [4.1, 2.2]), Box([7.5, 1.8], [8.1, 4.0]))
"""Obstacles of the 5-D corridor in (x, y): a slalom."""


def double_integrator_drag():
    """The 4-D plant (module docstring) with its exact L(u)."""
    from systems.plants import Plant

    def vector_field(x, u):
        return [x[2], x[3], -DRAG * x[2] + u[0], -DRAG * x[3] + u[1]]

    def growth_bound(u, box):
        L = np.zeros((4, 4))
        L[0, 2] = L[1, 3] = 1.0
        L[2, 2] = L[3, 3] = -DRAG
        return L

    return Plant("double_integrator_drag", vector_field, ("px", "py", "vx", "vy"),
                 ("ax", "ay"), Box([-1.0, -1.0], [1.0, 1.0]),
                 state_box=Box([0.0, 0.0, -1.0, -1.0], [10.0, 10.0, 1.0, 1.0]),
                 growth_bound=growth_bound)


def kinematic_car():
    """The 5-D plant (module docstring); L(u) derived."""
    from systems.plants import Plant

    def vector_field(x, u):
        return [x[3] * np.cos(x[2]), x[3] * np.sin(x[2]), x[3] * np.tan(x[4]) / CAR_LENGTH,
                u[0], u[1]]

    return Plant("kinematic_car_5d", vector_field, ("x", "y", "theta", "v", "delta"),
                 ("a", "omega"), Box([-1.0, -0.5], [1.0, 0.5]),
                 state_box=Box([0.0, 0.0, -0.6, 0.0, -0.3], [12.0, 4.0, 0.6, 0.6, 0.3]))


def cart_pole():
    """Drake's cart-pole from its SDF, |F| <= 40 N."""
    from systems.plants import Plant

    return Plant.from_multibody("package://drake/examples/multibody/cart_pole/cart_pole.sdf",
                                name="cart_pole_sdf", input_box=Box([-40.0], [40.0]))


def disc_cells(grid, center, radius) -> np.ndarray:
    """Cells whose position square (dimensions 0, 1) meets the disc (closed, conservative)."""
    centers = grid.centers()[:, :2]
    nearest = np.clip(np.asarray(center), centers - 0.5 * grid.eta[:2],
                      centers + 0.5 * grid.eta[:2])
    return np.sum((nearest - np.asarray(center)) ** 2, axis=1) <= radius**2


def box_cells(grid, boxes) -> np.ndarray:
    """Cells whose (x, y) square meets any of the boxes (closed)."""
    centers = grid.centers()[:, :2]
    half = 0.5 * grid.eta[:2]
    mask = np.zeros(grid.num_cells, dtype=bool)
    for b in boxes:
        mask |= np.all((centers + half >= b.lower) & (centers - half <= b.upper), axis=1)
    return mask


def setup(name: str, quick: bool, case_setup):
    """The ``CaseSetup`` of one case (``studies.bench_abcd``); quick: coarser grids."""
    from systems.abcd import AbstractionOptions, PlantAbstractionOptions, UniformGrid

    if name == "double_integrator_4d":
        plant = double_integrator_drag()
        eta = [0.4, 0.4, 0.2, 0.2] if quick else [0.2, 0.2, 0.1, 0.1]
        grid = UniformGrid.from_box(plant.state_box, eta)
        avoid = disc_cells(grid, *OBSTACLE_4D)
        target = grid.cells_inside(Box([8.6, 8.6, -0.3, -0.3], [9.8, 9.8, 0.3, 0.3]))
        options = PlantAbstractionOptions(
            AbstractionOptions(tau=0.5, substeps=4, use_translation_invariance=False),
            disturbance_bound=DISTURBANCE_4D)
        return case_setup(name, plant, grid, UniformGrid.from_box(plant.input_box, [0.5, 0.5]),
                          None, target, avoid, options, np.array([1.0, 1.0, 0.0, 0.0]),
                          note=f"drag c = {DRAG}, |w| <= {DISTURBANCE_4D.tolist()}, disc "
                               f"obstacle r = {OBSTACLE_4D[1]} at {OBSTACLE_4D[0].tolist()}")
    if name == "car_5d":
        plant = kinematic_car()
        eta = [0.2, 0.2, 0.2, 0.2, 0.2] if quick else [0.1, 0.1, 0.1, 0.1, 0.1]
        grid = UniformGrid.from_box(plant.state_box, eta)
        target = grid.cells_inside(Box([10.5, 0.5, -0.6, 0.0, -0.3], [12.0, 3.5, 0.6, 0.6, 0.3]))
        options = PlantAbstractionOptions(
            AbstractionOptions(tau=CAR_TAU, substeps=3, use_translation_invariance=False))
        return case_setup(name, plant, grid, UniformGrid.from_box(plant.input_box, [0.5, 0.25]),
                          None, target, box_cells(grid, CAR_OBSTACLES), options,
                          np.array([0.6, 2.0, 0.0, 0.3, 0.0]),
                          note=f"corridor [0, 12] x [0, 4], slalom obstacles "
                               f"{[(b.lower.tolist(), b.upper.tolist()) for b in CAR_OBSTACLES]}")
    if name == "cartpole_4d":
        plant = cart_pole()
        eta = [0.4, 0.04, 0.4, 0.2] if quick else [0.2, 0.02, 0.2, 0.1]
        grid = UniformGrid.from_box(Box([-1.5, np.pi - 0.3, -2.0, -1.0],
                                        [1.5, np.pi + 0.3, 2.0, 1.0]), eta)
        target = grid.cells_inside(Box([-1.0, np.pi - 0.08, -1.0, -0.5],
                                       [1.0, np.pi + 0.08, 1.0, 0.5]))
        options = PlantAbstractionOptions(
            AbstractionOptions(tau=0.05, substeps=4, use_translation_invariance=False))
        return case_setup(name, plant, grid, UniformGrid.from_box(plant.input_box, [8.0]), None,
                          target, None, options, np.array([0.0, np.pi + 0.1, 0.0, 0.0]),
                          note="cart_pole.sdf via Plant.from_multibody, L(u) derived")
    return None


CASES = ("double_integrator_4d", "cartpole_4d", "car_5d")
