r"""The 5-D car that wins: ``car_5d_lane``, a two-layer synthesis of a slalom in a lane.

``car_5d`` (``systems.abcd.catalog``) loses from its initial state. ``diagnose_synthesis``
and the measurements behind this case name three causes, each fixed here:

1. *Heading cells against the steering authority per step.* A post always meets at
   least two cells per dimension (its width is at least eta), so the abstraction lets
   the heading jump a cell (0.1 rad) per step in either direction, while the car turns
   at most v_max tan(delta_max) / l * tau = 0.028 rad per step (tau = 0.3 s). Lane
   keeping (a safety game on (y, theta, v, delta) with x periodic) is empty even at
   theta, delta cells of 0.05 rad; it is not at 0.025 rad with tau = 0.9 s (0.084 rad of
   authority per step): theta and delta are refined twice (``REFINEMENT``).
2. *Posts with edges on cell boundaries.* v' = a and delta' = omega are integrators: a
   post in v or delta is exactly one cell wide, and an input that shifts it by whole
   cells (a = 0 among them) puts both edges on cell boundaries, where SCOTS's closed
   recipe and rounding meet three cells. The inputs shift v and delta by odd multiples
   of half a cell (a = +-eta_v / (2 tau), omega = (2j + 1) eta_delta / (2 tau)), so
   every such post meets exactly two cells.
3. *Growth bound box.* The default growth box enlarges the domain by tau max|f|, so
   L(u) is bounded with v up to 1.5 m/s and delta up to 0.9 rad (tan' = 1.6): theta's post
   was 3.5 cells wide. Here ``growth_box`` is the state box plus half a fine cell, plus
   tau v_max tan(delta_max) / l in theta; this is sound for every post that stays in
   the domain because v(t) and delta(t) are affine on [0, tau] (from a cell to a post
   inside the box, the whole path is in the box), theta moves at most that far, and f
   does not depend on x, y.

The slalom itself: ``car_5d``'s obstacles (0.6 m wide, 3.4 m apart, from both sides) ask
for a lateral swing close to what a car of turning radius l / tan(delta_max) = 6.5 m can
do; here the obstacles ``LANE_OBSTACLES`` are 4.6 m apart and reach 2 m into the 4 m
corridor from each side: pass above the first, below the second. The fine grid is
needed only along the drive, so layer 2 (``systems.abcd.two_layer``) covers the coarse
winning set's frontier and a lane (``lane_cells``): |y - y_c(x)| <= ``LANE_HALF_WIDTH``
around a piecewise-linear centre line. Speed is kept in [0.4, 0.6] m/s (moving: each step
advances x by at least 1.2 fine cells). |w| <= ``LANE_DISTURBANCE`` on (x', y', theta')
(eq. 4.0.1). Quick mode (what the main job runs) solves the last part of the drive only.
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

LANE_STATE_BOX = Box([0.0, 0.0, -0.3, 0.4, -0.2], [12.0, 4.0, 0.3, 0.6, 0.2])
"""X (m, m, rad, m/s, rad): heading within 0.3 rad of the corridor, speed 0.4..0.6 m/s,
steering within 0.2 rad."""

COARSE_ETA = np.array([0.6, 0.2, 0.05, 0.1, 0.05])
"""Layer 1's cell widths."""

REFINEMENT = np.array([2, 2, 2, 1, 2])
"""Fine cells per coarse cell: layer 2's widths are (0.3, 0.1, 0.025, 0.1, 0.025)."""

LANE_OBSTACLES = (Box([2.4, 0.0], [3.0, 1.3]), Box([8.4, 2.7], [9.0, 4.0]))
"""The slalom's obstacles in (x, y): from below, then from above."""

LANE_CENTRE = (2.7, 2.0, 8.7, 2.0)
"""The lane's centre line y_c(x) (x0, y0, x1, y1 in m): y0 up to x0, y1 from x1 on, a half
cosine between (curvature at most (y0 - y1) pi^2 / (2 (x1 - x0)^2))."""

LANE_HALF_WIDTH = 1.1
"""|y - y_c(x)| of the lane (m)."""

LANE_TARGET = Box([10.5, 0.5, -1.0, 0.0, -1.0], [13.0, 3.5, 1.0, 1.0, 1.0])
"""The goal: x >= 10.5 m, y in [0.5, 3.5] m, any heading, speed and steering."""

LANE_INITIAL_STATE = np.array([0.6, 2.0, 0.0, 0.5, 0.0])
"""Where the drive starts (x, y, theta, v, delta)."""

LANE_DISTURBANCE = np.array([0.005, 0.005, 0.001, 0.0, 0.0])
"""W on (x', y', theta', v', delta') (m/s, m/s, rad/s)."""

QUICK_X_START = 9.0
"""Quick mode: the corridor from this x on (the last part of the drive and the goal)."""


@dataclass(frozen=True)
class LaneCase:
    """The case: the two-layer problem, the obstacles, the initial state and a note."""

    name: str
    problem: TwoLayerProblem
    obstacles: tuple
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


def lane_growth_box(state_box: Box, fine_eta, tau: float, disturbance) -> Box:
    """The state box plus half a fine cell, plus tau (v_max tan(delta_max) / l + W_theta)
    in theta (module docstring, cause 3)."""
    half = 0.5 * np.asarray(fine_eta, dtype=float)
    upper = state_box.upper + half
    margin = np.zeros(5)
    margin[2] = tau * (upper[3] * np.tan(upper[4]) / CAR_LENGTH + disturbance[2])
    return Box(state_box.lower - half - margin, upper + margin)


def lane_centre(x) -> np.ndarray:
    """y_c(x) of the lane (m): ``LANE_CENTRE``."""
    x0, y0, x1, y1 = LANE_CENTRE
    s = np.clip((np.asarray(x, dtype=float) - x0) / (x1 - x0), 0.0, 1.0)
    return y1 + 0.5 * (y0 - y1) * (1.0 + np.cos(np.pi * s))


def lane_cells(grid: UniformGrid) -> np.ndarray:
    """Cells whose (x, y) square meets the lane |y - y_c(x)| <= LANE_HALF_WIDTH."""
    centers = grid.centers()
    half = 0.5 * grid.eta
    xs = np.stack([centers[:, 0] - half[0], centers[:, 0], centers[:, 0] + half[0]])
    yc = lane_centre(xs)
    low, high = yc.min(axis=0) - LANE_HALF_WIDTH, yc.max(axis=0) + LANE_HALF_WIDTH
    return (centers[:, 1] + half[1] >= low) & (centers[:, 1] - half[1] <= high)


def obstacle_cells(grid: UniformGrid) -> np.ndarray:
    """Cells whose (x, y) square meets an obstacle (closed)."""
    centers = grid.centers()[:, :2]
    half = 0.5 * grid.eta[:2]
    mask = np.zeros(grid.num_cells, dtype=bool)
    for b in LANE_OBSTACLES:
        mask |= np.all((centers + half >= b.lower) & (centers - half <= b.upper), axis=1)
    return mask


def car_lane_case(quick: bool, x_start: float | None = None) -> LaneCase:
    """``car_5d_lane`` (module docstring); ``quick`` keeps x >= QUICK_X_START only
    (``x_start``: from there instead)."""
    box = LANE_STATE_BOX
    start = LANE_INITIAL_STATE.copy()
    x_start = QUICK_X_START if quick and x_start is None else x_start
    if x_start is not None:
        box = Box(np.r_[x_start, box.lower[1:]], box.upper)
        start[:2] = [x_start + 0.6, lane_centre(x_start + 0.6)]
    fine_eta = COARSE_ETA / REFINEMENT
    coarse = UniformGrid.from_box(box, COARSE_ETA)
    options = PlantAbstractionOptions(
        AbstractionOptions(tau=LANE_TAU, substeps=LANE_SUBSTEPS,
                           use_translation_invariance=False),
        disturbance_bound=LANE_DISTURBANCE,
        growth_box=lane_growth_box(box, fine_eta, LANE_TAU, LANE_DISTURBANCE))
    problem = TwoLayerProblem(kinematic_car(), coarse, REFINEMENT, lane_inputs(LANE_TAU),
                              options, target=lambda g: g.cells_inside(LANE_TARGET),
                              avoid=obstacle_cells, region=lane_cells, band=0)
    note = (f"slalom obstacles {[(b.lower.tolist(), b.upper.tolist()) for b in LANE_OBSTACLES]}"
            f", lane |y - y_c(x)| <= {LANE_HALF_WIDTH} m, tau = {LANE_TAU} s, eta coarse "
            f"{tuple(COARSE_ETA.tolist())} x {tuple(REFINEMENT.tolist())}, |w| <= "
            f"{tuple(LANE_DISTURBANCE.tolist())}")
    return LaneCase("car_5d_lane", problem, LANE_OBSTACLES, start, LANE_DISTURBANCE.copy(),
                    note)
