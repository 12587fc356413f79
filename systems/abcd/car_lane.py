r"""The 5-D car that wins: ``car_5d_lane``, a two-layer synthesis of a drive down a lane.

``car_5d`` (``systems.abcd.catalog``) loses from its initial state. ``diagnose_synthesis``
reports posts that hold their own cell and meet losing cells; the measurements behind this
case name the causes, each addressed here:

1. *Heading cells against the steering authority per step.* A post is at least one cell
   wide, so it meets at least two cells per dimension: the abstraction lets the heading jump
   a cell (0.1 rad in car_5d) per step either way, while the car turns at most
   v_max tan(delta_max) / l * tau = 0.028 rad per step (tau = 0.3 s). A lane-keeping safety
   game on (y, theta, v, delta) (x periodic, one cell) is empty at theta, delta cells of
   0.05 rad and tau = 0.9 s; at 0.025 rad it is not (with the inputs of 2). Heading and
   steering cells are refined twice (``REFINEMENT``), tau is 0.9 s.
2. *Posts with edges on cell boundaries.* v' = a and delta' = omega are integrators: a post
   in v or delta is exactly one cell wide, and an input that shifts it by whole cells
   (a = 0 among them) puts both edges on cell boundaries, where SCOTS's closed recipe and
   rounding meet three cells. The inputs (``lane_inputs``) shift v and delta by odd
   multiples of half a fine cell, so every such post meets exactly two.
3. *The growth box.* The default growth box enlarges the domain by tau max|f|, so L(u) is
   bounded with v and delta far past their limits. Here ``growth_box`` is the box the grid
   covers, plus tau (v_max tan(delta_max) / l + W_theta) in theta
   (``lane_growth_box``): sound for every post that stays in the domain, because v(t) and
   delta(t) are affine on [0, tau] (from a cell to a post inside the box, the whole path is
   inside), theta moves at most that far, and f does not depend on x and y.
4. *The task.* car_5d's slalom (obstacles 0.6 m long, 3.4 m apart, from both sides, whose
   free bands in y do not overlap) asks for a lateral swing close to what a car of turning
   radius l / tan(delta_max) = 6.5 m can do. With posts a few cells wide the abstraction can
   keep the car in a lane (the lane-keeping game above has an invariant set once the lane is
   about 2 m wide) but cannot steer it across one: two obstacles that narrow this case's
   2.2 m lane by 0.2 m from alternate sides (at x = 5.4 and 8.4 m) cut that invariant set,
   and the winning set then dies about 3 m from the start (measured while building this
   case). ``car_5d_lane`` is
   therefore the drive down a lane (the walls y = 0.9 and 3.1 m are the avoid set: the
   domain ends there) from ``LANE_INITIAL_STATE`` to ``LANE_TARGET``, 10 m on, under
   disturbance; obstacles inside the lane are left open.

Layer 1 solves the coarse grid (x and y cells twice as wide) everywhere; layer 2
(``systems.abcd.two_layer``) the fine grid on the lane and the coarse winning set, whose fine
cells it takes as won. Speed is kept in [0.4, 0.6] m/s, steering in [-0.2, 0.2] rad, heading
in [-0.3, 0.3] rad; |w| <= ``LANE_DISTURBANCE`` on (x', y', theta') (eq. 4.0.1). Quick mode
(what the tests run) solves the last part of the drive only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from systems.abcd.abstraction import AbstractionOptions
from systems.abcd.grid import UniformGrid
from systems.abcd.plant_abstraction import PlantAbstractionOptions
from systems.abcd.two_layer import TwoLayerProblem
from systems.box import Box
from systems.plants.kinematic_car import CAR_LENGTH, kinematic_car

LANE_TAU = 0.9
"""Sampling time (s): three times car_5d's, for steering authority per step."""

LANE_SUBSTEPS = 6
"""RK4 substeps per tau."""

LANE_STATE_BOX = Box([0.0, 0.9, -0.3, 0.4, -0.2], [12.0, 3.1, 0.3, 0.6, 0.2])
"""X (m, m, rad, m/s, rad): a lane 2.2 m wide, heading within 0.3 rad of it, speed 0.4..0.6
m/s, steering within 0.2 rad."""

COARSE_ETA = np.array([0.6, 0.2, 0.025, 0.1, 0.025])
"""Layer 1's cell widths."""

REFINEMENT = np.array([2, 2, 1, 1, 1])
"""Fine cells per coarse cell: layer 2's widths are (0.3, 0.1, 0.025, 0.1, 0.025) (heading and
steering are fine on both layers: a coarser heading or steering cell loses everywhere)."""

LANE_TARGET = Box([10.5, 0.0, -1.0, 0.0, -1.0], [13.0, 4.0, 1.0, 1.0, 1.0])
"""The goal: x >= 10.5 m in the lane, any heading, speed and steering."""

LANE_INITIAL_STATE = np.array([0.6, 2.0, 0.0, 0.5, 0.0])
"""Where the drive starts (x, y, theta, v, delta)."""

LANE_DISTURBANCE = np.array([0.005, 0.005, 0.001, 0.0, 0.0])
"""W on (x', y', theta', v', delta') (m/s, m/s, rad/s)."""

QUICK_X_START = 9.0
"""Quick mode: the corridor from this x on (the last part of the drive and the goal)."""


@dataclass(frozen=True)
class LaneCase:
    """The case: the two-layer problem, the initial state, the disturbance bound and a note."""

    name: str
    problem: TwoLayerProblem
    initial_state: np.ndarray
    disturbance: np.ndarray
    note: str


def lane_inputs(tau: float = LANE_TAU, fine_eta=None) -> UniformGrid:
    """a = +-eta_v / (2 tau); omega = (2j + 1) eta_delta / (2 tau), j = -4..3 (16 inputs).

    Every input moves v and delta by an odd number of half (fine) cells per step
    (module docstring, cause 2).
    """
    eta = COARSE_ETA / REFINEMENT if fine_eta is None else np.asarray(fine_eta, dtype=float)
    da, dw = eta[3] / tau, eta[4] / tau
    return UniformGrid(np.array([-0.5 * da, -3.5 * dw]), np.array([da, dw]),
                       np.array([2, 8]), (False, False))


def coarse_grid_over(box: Box, fine_eta, refinement) -> UniformGrid:
    """The coarse grid whose refinement is ``UniformGrid.from_box(box, fine_eta)`` (cells
    centred on the box's corners, heading and steering cells centred on 0), padded at the top
    to whole coarse cells."""
    fine = UniformGrid.from_box(box, fine_eta)
    k = np.asarray(refinement, dtype=np.int64)
    eta = fine.eta * k
    return UniformGrid(fine.origin - 0.5 * fine.eta + 0.5 * eta, eta, -(-fine.counts // k),
                       fine.periodic)


def lane_growth_box(covered: Box, tau: float, disturbance) -> Box:
    """The box the grid covers, plus tau (v_max tan(delta_max) / l + W_theta) in theta
    (module docstring, cause 3)."""
    margin = np.zeros(5)
    margin[2] = tau * (covered.upper[3] * np.tan(covered.upper[4]) / CAR_LENGTH
                       + disturbance[2])
    return Box(covered.lower - margin, covered.upper + margin)


def lane_cells(grid: UniformGrid) -> np.ndarray:
    """Cells whose y interval meets the lane LANE_STATE_BOX's y range (layer 2's region: the
    top row a padded coarse cell adds is left out)."""
    centers, half = grid.centers()[:, 1], 0.5 * grid.eta[1]
    return (centers + half > LANE_STATE_BOX.lower[1]) & (centers - half < LANE_STATE_BOX.upper[1])


def car_lane_case(quick: bool, x_start: float | None = None) -> LaneCase:
    """``car_5d_lane`` (module docstring); ``quick`` keeps x >= QUICK_X_START only
    (``x_start``: from there instead)."""
    box = LANE_STATE_BOX
    start = LANE_INITIAL_STATE.copy()
    x_start = QUICK_X_START if quick and x_start is None else x_start
    if x_start is not None:
        box = Box(np.r_[x_start, box.lower[1:]], box.upper)
        start[0] = x_start + 0.6
    coarse = coarse_grid_over(box, COARSE_ETA / REFINEMENT, REFINEMENT)
    options = PlantAbstractionOptions(
        AbstractionOptions(tau=LANE_TAU, substeps=LANE_SUBSTEPS,
                           use_translation_invariance=False),
        disturbance_bound=LANE_DISTURBANCE,
        growth_box=lane_growth_box(coarse.covered_box, LANE_TAU, LANE_DISTURBANCE))
    problem = TwoLayerProblem(kinematic_car(), coarse, REFINEMENT, lane_inputs(LANE_TAU),
                              options, target=lambda g: g.cells_inside(LANE_TARGET),
                              region=lane_cells, band=0)
    note = (f"lane y in [{LANE_STATE_BOX.lower[1]:g}, {LANE_STATE_BOX.upper[1]:g}] m, "
            f"tau = {LANE_TAU} s, eta coarse "
            f"{tuple(COARSE_ETA.tolist())} x {tuple(REFINEMENT.tolist())}, |w| <= "
            f"{tuple(LANE_DISTURBANCE.tolist())}")
    return LaneCase("car_5d_lane", problem, start, LANE_DISTURBANCE.copy(), note)
