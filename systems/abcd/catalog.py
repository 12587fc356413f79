r"""The ABCD cases every study, benchmark and test shares: :class:`CaseSetup`, :func:`setup_case`.

A case is a plant, a state grid (or a tube around a reference), an input grid, a domain,
a target, an avoid set, the abstraction options and an initial state. By name
(:func:`case_names`):

- the paper's tubes (chapter 4.3): ``pendulum`` (the last ``PENDULUM_WINDOW`` s of the
  chapter-2 swing-up reference) and ``unicycle`` (a straight reference), each also with
  disturbance (``_w``);
- SCOTS v0.2's vehicle example (reach-avoid), ``scots_vehicle``, and the same on the
  generic path (``scots_vehicle_full_rk4``);
- with the suffix ``_inter``, the disturbed tubes and the vehicle with
  ``AbstractionOptions(inter_sample=True)``;
- past three dimensions (:data:`BEYOND_CASES`), on the generic (compiled) path:
  ``double_integrator_4d`` (``systems.plants.double_integrator_drag``, |w| <= W on the
  velocities; reach-avoid from the lower left to a box at the upper right around a disc
  obstacle), ``car_5d`` (``systems.plants.kinematic_car`` in a corridor with two obstacles,
  a slalom; L(u) derived) and ``cartpole_4d`` (``cart_pole.sdf`` around the upright,
  |F| <= 40 N; reach a small box around the upright with the derived L(u)). Every one is
  translation-invariant in its positions; the cases switch the invariance shortcut off,
  to measure the generic path a plant without that structure takes.

:func:`cart_pole_tube_case` is the 4-D reach-avoid problem in a tube around the end of the
``cart_pole.sdf`` swing-up (``systems.trajopt.catalog.cart_pole_sdf_swing_up``), with
|w| <= ``CART_POLE_DISTURBANCE`` on the accelerations (eq. 4.0.1).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from systems.abcd.abstraction import AbstractionOptions
from systems.abcd.grid import UniformGrid
from systems.abcd.plant_abstraction import PlantAbstractionOptions
from systems.abcd.tube import TubeOptions, build_tube
from systems.box import Box
from systems.errors import ParameterError
from systems.plants.cart_pole import cart_pole_sdf
from systems.plants.double_integrator_drag import DRAG, double_integrator_drag
from systems.plants.kinematic_car import kinematic_car
from systems.plants.pendulum import Pendulum
from systems.plants.scots_vehicle import SCOTS_VEHICLE_TARGET, ScotsVehicle, scots_obstacle_cells
from systems.plants.unicycle import Unicycle
from systems.trajopt.catalog import (
    CART_POLE_SDF_FORCE_LIMIT,
    cart_pole_sdf_reference,
    paper_reference,
)
from systems.trajopt.reference import Reference


@dataclass(frozen=True)
class CaseSetup:
    """Everything a case needs: plant, grid, domain, goal, options, initial state."""

    name: str
    plant: object
    grid: object
    input_grid: object
    domain: np.ndarray | None
    target: np.ndarray
    avoid: np.ndarray | None
    options: object
    initial_state: np.ndarray
    tube: object = None
    reference: object = None
    note: str = ""


PAPER = {
    "pendulum": {"abstraction_s": 0.8127, "synthesis_s": 0.01404, "ram_gb": 0.068},
    "pendulum_w": {"abstraction_s": 0.8104, "synthesis_s": 0.0325, "ram_gb": 0.0798},
    "unicycle": {"abstraction_s": 124.925, "synthesis_s": 7.85452, "ram_gb": float("nan")},
    "unicycle_w": {"abstraction_s": 135.014, "synthesis_s": 7.99881, "ram_gb": 8.54},
    "scots_vehicle": {"abstraction_s": 2.8, "synthesis_s": 0.19, "ram_gb": 0.266},
    "scots_vehicle_full_rk4": {"abstraction_s": 2.8, "synthesis_s": 0.19, "ram_gb": 0.266},
}
"""The paper's CPU times and RAM (GAMARA, Xeon 2.4 GHz); SCOTS v0.2's for its vehicle."""

NO_REFERENCE = {"abstraction_s": float("nan"), "synthesis_s": float("nan"), "ram_gb": float("nan")}
"""Between-samples cases: neither the paper nor SCOTS has them."""

PAPER_CASES = ("pendulum", "pendulum_w", "unicycle", "unicycle_w")
"""Cases whose reference's initial state must win (the paper's tubes)."""

INTER_SUFFIX = "_inter"
INTER_CASES = ("pendulum_w", "unicycle_w", "scots_vehicle")
"""Cases also run with ``inter_sample=True`` (the paper's disturbed tubes and SCOTS's vehicle)."""

BEYOND_CASES = ("double_integrator_4d", "cartpole_4d", "car_5d")
"""Cases past three dimensions on the generic (compiled) path."""

PENDULUM_WINDOW = 0.95
"""The paper's tube covers t in [1, 1.95] of its 1.95 s swing-up: the last 0.95 s."""

UNICYCLE_LENGTH, UNICYCLE_TIME = 10.0, 10.3
QUICK_UNICYCLE_LENGTH, QUICK_UNICYCLE_TIME = 2.0, 2.06

DISTURBANCE_4D = np.array([0.0, 0.0, 0.02, 0.02])
"""W of the 4-D case: on the velocities."""

OBSTACLE_4D = (np.array([5.0, 5.0]), 1.5)
"""Disc obstacle of the 4-D case: centre, radius (m)."""

CAR_TAU = 0.3
"""Sampling time of the 5-D car (s)."""

CAR_OBSTACLES = (Box([3.5, 0.0], [4.1, 2.2]), Box([7.5, 1.8], [8.1, 4.0]))
"""Obstacles of the 5-D corridor in (x, y): a slalom."""

CART_POLE_4D_FORCE_LIMIT = 40.0
"""|F| of the ``cartpole_4d`` case (N)."""

CART_POLE_TAU = 0.04
CART_POLE_SUBSTEPS = 5
CART_POLE_ETA = np.array([0.01, 0.01, 0.04, 0.06])
"""Cell widths of the cart-pole tube case (m, rad, m/s, rad/s)."""
CART_POLE_DISTURBANCE = np.array([0.0, 0.0, 0.2, 0.2])
"""|w| on (p_dot, theta_dot, p_ddot, theta_ddot): accelerations of 0.2 m/s^2 and 0.2 rad/s^2."""


@dataclass(frozen=True)
class CartPoleTubeSizes:
    """Sizes of the cart-pole tube case: the window (s) of the swing-up's end the tube covers,
    its half-width in cells, the input step (N), and the multi-starts of its reference."""

    window: float
    radius_cells: int
    input_step: float
    reference_starts: int
    reference_workers: int


CART_POLE_TUBE_SIZES = {True: CartPoleTubeSizes(0.2, 4, 16.0, 2, 1),
                        False: CartPoleTubeSizes(0.3, 6, 10.0, 6, 2)}
"""Quick and full sizes of :func:`cart_pole_tube_setup`."""


def case_names(quick: bool, beyond: bool = False) -> list[str]:
    """The paper's cases and SCOTS's vehicle (chapter 4); ``beyond`` adds the 4-D and 5-D ones."""
    names = ["pendulum", "pendulum_w", "unicycle", "unicycle_w", "scots_vehicle"]
    names += [n + INTER_SUFFIX for n in INTER_CASES]
    names = names if quick else names + ["scots_vehicle_full_rk4"]
    return names + list(BEYOND_CASES) if beyond else names


def paper_figures(name: str) -> dict:
    """The paper's (or SCOTS's) abstraction_s, synthesis_s and ram_gb of a case (NaN if none)."""
    return PAPER.get(name, NO_REFERENCE)


def unicycle_reference(length: float, duration: float) -> Reference:
    """Straight reference (0, 0, pi/2) -> (0, length, pi/2): v = length / duration, omega = 0."""
    t = np.linspace(0.0, duration, 11)
    v = length / duration
    states = np.vstack([0.0 * t, v * t, np.full_like(t, np.pi / 2)])
    derivatives = np.vstack([0.0 * t, np.full_like(t, v), 0.0 * t])
    return Reference(t, states, derivatives, np.vstack([np.full_like(t, v), 0.0 * t]), "zoh",
                     method="analytic straight line", goal=states[:, -1])


def setup_case(name: str, quick: bool) -> CaseSetup:
    """Build one case (plant, tube or grid, options) by name (``_inter``: between samples too)."""
    if name.endswith(INTER_SUFFIX) and name.removesuffix(INTER_SUFFIX) in INTER_CASES:
        base = _setup_base_case(name.removesuffix(INTER_SUFFIX), quick)
        options = replace(base.options, abstraction=replace(base.options.abstraction,
                                                            inter_sample=True))
        return replace(base, name=name, options=options,
                       note=base.note + "; avoid set and domain hold between samples")
    return _setup_base_case(name, quick)


def _setup_base_case(name: str, quick: bool) -> CaseSetup:
    builders = {"pendulum": _pendulum, "pendulum_w": _pendulum, "unicycle": _unicycle,
                "unicycle_w": _unicycle, "scots_vehicle": _scots_vehicle,
                "scots_vehicle_full_rk4": _scots_vehicle,
                "double_integrator_4d": _double_integrator_4d, "car_5d": _car_5d,
                "cartpole_4d": _cartpole_4d}
    if name not in builders:
        raise ParameterError(f"unknown case {name!r}; cases are {case_names(False)}")
    return builders[name](name, quick)


def _pendulum(name: str, quick: bool) -> CaseSetup:
    reference = paper_reference("pendulum_swing_up")
    plant = Pendulum(input_limit=4.0)
    window = 0.3 if quick else PENDULUM_WINDOW
    tube_options = TubeOptions(eta=[0.001, 0.01], radius_cells=[10, 10], node_spacing=0.01,
                               t_start=reference.t_f - window, t_end=reference.t_f)
    note = "state box X = [-2, 4] x [-3, 1]"
    try:
        tube = build_tube(reference, tube_options, Box([-2.0, -3.0], [4.0, 1.0]))
    except ParameterError:
        tube = build_tube(reference, tube_options)
        note = "the tube leaves X = [-2, 4] x [-3, 1]: gridded its bounding box"
    w = np.array([0.01, 0.01]) if name == "pendulum_w" else None
    options = PlantAbstractionOptions(AbstractionOptions(tau=0.01, substeps=10),
                                      disturbance_bound=w)
    return CaseSetup(name, plant, tube.grid, UniformGrid.from_box(plant.input_box, [1.0]),
                     tube.domain, tube.goal, None, options, tube.node_states[0], tube,
                     reference, note)


def _unicycle(name: str, quick: bool) -> CaseSetup:
    length, duration = ((QUICK_UNICYCLE_LENGTH, QUICK_UNICYCLE_TIME) if quick
                        else (UNICYCLE_LENGTH, UNICYCLE_TIME))
    reference = unicycle_reference(length, duration)
    plant = Unicycle(input_limit=2.4)
    tube = build_tube(reference, TubeOptions(eta=[0.025, 0.025, 0.03], radius_cells=[7, 7, 7],
                                             node_spacing=0.1))
    w = np.array([0.0, 0.025, 0.025]) if name == "unicycle_w" else None
    eta_u = [0.6, 0.6] if quick else [0.3, 0.3]
    options = PlantAbstractionOptions(AbstractionOptions(tau=0.1, substeps=10),
                                      disturbance_bound=w)
    return CaseSetup(name, plant, tube.grid, UniformGrid.from_box(plant.input_box, eta_u),
                     tube.domain, tube.goal, None, options, reference.states[:, 0], tube,
                     reference, f"straight reference of length {length} over {duration} s")


def _scots_vehicle(name: str, quick: bool) -> CaseSetup:
    plant = ScotsVehicle()
    eta = [0.2, 0.2, 0.35] if quick else [0.2, 0.2, 0.2]
    grid = UniformGrid.from_box(plant.state_box, eta)
    options = PlantAbstractionOptions(AbstractionOptions(
        tau=0.3, substeps=10, use_translation_invariance=name == "scots_vehicle"))
    return CaseSetup(name, plant, grid, UniformGrid.from_box(plant.input_box, [0.3, 0.3]),
                     None, grid.cells_inside(SCOTS_VEHICLE_TARGET), scots_obstacle_cells(grid),
                     options, np.array([0.6, 0.6, 0.0]), note="SCOTS v0.2 vehicle.cc")


def _double_integrator_4d(name: str, quick: bool) -> CaseSetup:
    plant = double_integrator_drag()
    eta = [0.4, 0.4, 0.2, 0.2] if quick else [0.2, 0.2, 0.1, 0.1]
    grid = UniformGrid.from_box(plant.state_box, eta)
    avoid = disc_cells(grid, *OBSTACLE_4D)
    target = grid.cells_inside(Box([8.6, 8.6, -0.3, -0.3], [9.8, 9.8, 0.3, 0.3]))
    options = PlantAbstractionOptions(
        AbstractionOptions(tau=0.5, substeps=4, use_translation_invariance=False),
        disturbance_bound=DISTURBANCE_4D)
    return CaseSetup(name, plant, grid, UniformGrid.from_box(plant.input_box, [0.5, 0.5]),
                     None, target, avoid, options, np.array([1.0, 1.0, 0.0, 0.0]),
                     note=f"drag c = {DRAG}, |w| <= {DISTURBANCE_4D.tolist()}, disc "
                          f"obstacle r = {OBSTACLE_4D[1]} at {OBSTACLE_4D[0].tolist()}")


def _car_5d(name: str, quick: bool) -> CaseSetup:
    plant = kinematic_car()
    eta = [0.2, 0.2, 0.2, 0.2, 0.2] if quick else [0.1, 0.1, 0.1, 0.1, 0.1]
    grid = UniformGrid.from_box(plant.state_box, eta)
    target = grid.cells_inside(Box([10.5, 0.5, -0.6, 0.0, -0.3], [12.0, 3.5, 0.6, 0.6, 0.3]))
    options = PlantAbstractionOptions(
        AbstractionOptions(tau=CAR_TAU, substeps=3, use_translation_invariance=False))
    return CaseSetup(name, plant, grid, UniformGrid.from_box(plant.input_box, [0.5, 0.25]),
                     None, target, box_cells(grid, CAR_OBSTACLES), options,
                     np.array([0.6, 2.0, 0.0, 0.3, 0.0]),
                     note=f"corridor [0, 12] x [0, 4], slalom obstacles "
                          f"{[(b.lower.tolist(), b.upper.tolist()) for b in CAR_OBSTACLES]}")


def cartpole_4d_plant():
    """The plant of ``cartpole_4d``: ``cart_pole.sdf`` with |F| <= CART_POLE_4D_FORCE_LIMIT."""
    return cart_pole_sdf(CART_POLE_4D_FORCE_LIMIT)


def _cartpole_4d(name: str, quick: bool) -> CaseSetup:
    plant = cartpole_4d_plant()
    eta = [0.4, 0.04, 0.4, 0.2] if quick else [0.2, 0.02, 0.2, 0.1]
    grid = UniformGrid.from_box(Box([-1.5, np.pi - 0.3, -2.0, -1.0],
                                    [1.5, np.pi + 0.3, 2.0, 1.0]), eta)
    target = grid.cells_inside(Box([-1.0, np.pi - 0.08, -1.0, -0.5],
                                   [1.0, np.pi + 0.08, 1.0, 0.5]))
    options = PlantAbstractionOptions(
        AbstractionOptions(tau=0.05, substeps=4, use_translation_invariance=False))
    return CaseSetup(name, plant, grid, UniformGrid.from_box(plant.input_box, [8.0]), None,
                     target, None, options, np.array([0.0, np.pi + 0.1, 0.0, 0.0]),
                     note="cart_pole.sdf via Plant.from_multibody, L(u) derived")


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


def cart_pole_tube_case(plant, reference, window: float, radius_cells: int,
                        input_step: float, name: str = "cart_pole_w",
                        allow_failed_reference: bool = False) -> CaseSetup:
    """The 4-D reach-avoid problem: tube, input alphabet, domain, goal and abstraction options.

    The tube covers the last ``window`` s of ``reference`` (the ``cart_pole.sdf``
    swing-up) at node spacing tau, ``radius_cells`` cells wide on each side; inputs
    every ``input_step`` N of the plant's box; |w| <= CART_POLE_DISTURBANCE. A failed
    reference is refused unless ``allow_failed_reference`` (:func:`build_tube`).
    """
    tube = build_tube(reference, TubeOptions(
        eta=CART_POLE_ETA, radius_cells=np.full(4, radius_cells), node_spacing=CART_POLE_TAU,
        t_start=reference.t_f - window, t_end=reference.t_f),
        allow_failed_reference=allow_failed_reference)
    inputs = UniformGrid.from_box(plant.input_box, [input_step])
    # The domain as flat indices: default_growth_box stumbles on an empty chunk of a sparse
    # 4-D domain mask (a numpy max over zero points); flat indices never give one.
    domain = np.flatnonzero(tube.domain)
    options = PlantAbstractionOptions(AbstractionOptions(tau=CART_POLE_TAU,
                                                         substeps=CART_POLE_SUBSTEPS),
                                      disturbance_bound=CART_POLE_DISTURBANCE)
    note = (f"cart_pole.sdf, tube over the last {window:g} s of the swing-up, eta = "
            f"{tuple(CART_POLE_ETA.tolist())}, inputs every {input_step:g} N")
    return CaseSetup(name, plant, tube.grid, inputs, domain, tube.goal, None, options,
                     tube.node_states[0], tube, reference, note)


def cart_pole_tube_setup(quick: bool, reference=None, name: str = "cart_pole_w",
                         allow_failed_reference: bool = False) -> CaseSetup:
    """:func:`cart_pole_tube_case` at :data:`CART_POLE_TUBE_SIZES` on ``cart_pole.sdf``
    (|F| <= CART_POLE_SDF_FORCE_LIMIT); ``reference`` None solves its swing-up
    (``systems.trajopt.catalog.cart_pole_sdf_reference``), else it must belong to the plant.

    Raises
    ------
    FailedReferenceError
        The swing-up reference is "failed" and ``allow_failed_reference`` is False
        (:func:`build_tube`; "acceptable" warns).
    """
    plant, size = cart_pole_sdf(CART_POLE_SDF_FORCE_LIMIT), CART_POLE_TUBE_SIZES[quick]
    if reference is None:
        reference = cart_pole_sdf_reference(plant, size.reference_starts,
                                            size.reference_workers).best
    else:
        reference.check_plant(plant)
    return cart_pole_tube_case(plant, reference, size.window, size.radius_cells,
                               size.input_step, name, allow_failed_reference)
