"""The trajectory problems every study, benchmark and test shares, by name.

The paper's three problems (section 2.3), shared by the chapter 2-4 studies; a
textbook cart-pole swing-up beyond the paper (a 4-state plant built with the public
Plant API); and the swing-up of Drake's ``cart_pole.sdf`` on a track (the beyond and
comparison studies' reference, with the tracker weights both use).

The paper does not state its objective. It most likely minimised the integral
of u^2 with free t_f in OptimTraj, where fmincon stopped on a flat stretch, so
its t_f values (1.9514, 2.5444, 11.3 s) are not true optima. The default here
is the integral of u^2 plus ``TIME_WEIGHT`` * t_f with free t_f, which is well
posed; ``fixed_time=True`` gives min-effort with t_f fixed to the paper's value.
The paper bounds u only for the pendulum (|u| <= 5); the same bound is used
for the 3-state system.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable

import numpy as np

from systems.box import Box
from systems.errors import ParameterError, SolverFailedError
from systems.plants.cart_pole import cartpole
from systems.plants.nonlinear3d import Nonlinear3D
from systems.plants.pendulum import Pendulum
from systems.plants.plant import Plant
from systems.trajopt.multistart import MultiStartOptions
from systems.trajopt.options import CollocationOptions, MultipleShootingOptions
from systems.trajopt.problem import PathConstraint, TrajectoryProblem
from systems.trajopt.reference import Reference
from systems.trajopt.solve import solve_multistart

TIME_WEIGHT = 0.1
"""w in the objective integral(u^2) + w t_f."""

NUM_SEGMENTS = 20
INPUT_LIMIT = 5.0

PAPER_FINAL_TIME = {
    "pendulum_swing_up": 1.9514,
    "pendulum_moving_start": 2.5444,
    "nonlinear3d_transfer": 11.3,
}
"""t_f of the paper's Tables 2.2-2.4."""

PAPER_CPU_SECONDS = {
    "pendulum_swing_up": {"collocation": 2.01, "multiple_shooting": 10.13},
    "pendulum_moving_start": {"collocation": 3.62, "multiple_shooting": 30.54},
    "nonlinear3d_transfer": {"collocation": 4.71, "multiple_shooting": 12.60},
}
"""CPU time of the paper's Tables 2.2-2.4 (OptimTraj/MATLAB, Intel i7-8565U)."""


def pendulum_swing_up(
    num_segments: int = NUM_SEGMENTS, fixed_time: bool = False, time_weight: float = TIME_WEIGHT,
) -> TrajectoryProblem:
    """Pendulum experiment one (Fig. 2.3): (0, 0) -> (pi, 0), |u| <= 5."""
    return _problem("pendulum_swing_up", Pendulum(input_limit=INPUT_LIMIT), [0.0, 0.0],
                    [np.pi, 0.0], num_segments, fixed_time, time_weight, (0.5, 10.0))


def pendulum_moving_start(
    num_segments: int = NUM_SEGMENTS, fixed_time: bool = False, time_weight: float = TIME_WEIGHT,
) -> TrajectoryProblem:
    """Pendulum experiment two (Fig. 2.7): (-0.5, 3) -> (pi, 0), |u| <= 5."""
    return _problem("pendulum_moving_start", Pendulum(input_limit=INPUT_LIMIT), [-0.5, 3.0],
                    [np.pi, 0.0], num_segments, fixed_time, time_weight, (0.5, 10.0))


def nonlinear3d_transfer(
    num_segments: int = NUM_SEGMENTS, fixed_time: bool = False, time_weight: float = TIME_WEIGHT,
) -> TrajectoryProblem:
    """The 3-state system (eq. 2.3.2, Fig. 2.11): (-pi, -pi, -pi) -> (0, 0, 0), |u| <= 5."""
    return _problem("nonlinear3d_transfer", Nonlinear3D(input_limit=INPUT_LIMIT),
                    [-np.pi] * 3, [0.0] * 3, num_segments, fixed_time, time_weight, (1.0, 30.0))


def _problem(name, plant, start, goal, num_segments, fixed_time, time_weight, bounds):
    t_paper = PAPER_FINAL_TIME[name]
    return TrajectoryProblem(
        plant=plant, num_segments=num_segments, initial_state=np.array(start),
        goal_state=np.array(goal),
        final_time=t_paper if fixed_time else None, final_time_bounds=bounds,
        time_weight=0.0 if fixed_time else time_weight, final_time_guess=t_paper,
        name=name + ("_fixed_time" if fixed_time else ""),
    )


PROBLEMS: dict[str, Callable[..., TrajectoryProblem]] = {
    "pendulum_swing_up": pendulum_swing_up,
    "pendulum_moving_start": pendulum_moving_start,
    "nonlinear3d_transfer": nonlinear3d_transfer,
}
"""The paper's three problems (chapters 2-4 iterate over these)."""

CARTPOLE_FORCE_LIMIT = 10.0
CARTPOLE_FINAL_TIME = 2.5
CARTPOLE_SEGMENTS = 40


def cartpole_swing_up(num_segments: int = CARTPOLE_SEGMENTS, fixed_time: bool = True,
                      time_weight: float = TIME_WEIGHT) -> TrajectoryProblem:
    """(0, 0, 0, 0) -> (0, pi, 0, 0), min integral F^2, u(t_f) = 0, t_f = 2.5 s fixed
    (or free in [1, 5] with cost ``time_weight`` t_f). Beyond the paper."""
    return TrajectoryProblem(
        plant=cartpole(CARTPOLE_FORCE_LIMIT), num_segments=num_segments, initial_state=np.zeros(4),
        goal_state=np.array([0.0, np.pi, 0.0, 0.0]),
        final_time=CARTPOLE_FINAL_TIME if fixed_time else None, final_time_bounds=(1.0, 5.0),
        time_weight=0.0 if fixed_time else time_weight, final_time_guess=CARTPOLE_FINAL_TIME,
        final_input=np.zeros(1), name="cartpole_swing_up" + ("_fixed_time" if fixed_time else ""),
    )


BENCH_PROBLEMS: dict[str, Callable[..., TrajectoryProblem]] = PROBLEMS | {
    "cartpole_swing_up": cartpole_swing_up}
"""Every named problem: the paper's three and the cart-pole."""


def make_problem(name: str, num_segments: int | None = None,
                 fixed_time: bool = False) -> TrajectoryProblem:
    """One of :data:`BENCH_PROBLEMS` by name (default N: 20, the cart-pole 40)."""
    if name not in BENCH_PROBLEMS:
        raise ParameterError(f"unknown problem {name!r}; valid names are "
                             f"{sorted(BENCH_PROBLEMS)}")
    if num_segments is None:
        num_segments = CARTPOLE_SEGMENTS if name == "cartpole_swing_up" else NUM_SEGMENTS
    return BENCH_PROBLEMS[name](num_segments=num_segments, fixed_time=fixed_time)


GOAL_INPUT = 0.0
"""u_f of every paper goal: (pi, 0) and (0, 0, 0) are equilibria with u = 0."""

REFERENCE_STARTS = MultiStartOptions(starts=6, seed=0)
"""Multi-start of :func:`paper_reference`: the straight line and 5 seeded guesses."""

_log = logging.getLogger(__name__)


def paper_reference(name: str, num_segments: int = NUM_SEGMENTS,
                    fixed_time: bool = False) -> Reference:
    """The reference of one paper problem by the default method (collocation, SNOPT), ending
    at the goal equilibrium (x_f, u_f = 0), so that the tracker's law is continuous at t_f.

    It is the best of :data:`REFERENCE_STARTS` (seeded, so deterministic): the lowest cost
    whose quality is not "failed". This is the reference the chapter-3 and chapter-4
    studies track; chapter 2 compares the methods without the terminal-input constraint.

    Raises
    ------
    SolverFailedError
        Every start failed, or the best reference's quality is "failed" (it never
        returns a bad reference). An "acceptable" one is returned with a logged warning.
    """
    problem = make_problem(name, num_segments, fixed_time)
    problem = dataclasses.replace(problem, final_input=np.full(problem.m, GOAL_INPUT))
    reference = solve_multistart(problem, CollocationOptions(), REFERENCE_STARTS).best
    if reference.quality == "failed":
        raise SolverFailedError(f"paper_reference({name!r}): quality failed: "
                                f"{reference.quality_detail}", reference.status)
    if reference.quality == "acceptable":
        _log.warning("paper_reference(%r) is only acceptable: %s", name,
                     reference.quality_detail)
    return reference


CART_POLE_SDF_FORCE_LIMIT = 80.0
"""|F| of the cart_pole.sdf plant the swing-up's tracker saturates at (N)."""
CART_POLE_SDF_REFERENCE_FORCE_LIMIT = 70.0
"""|F| of the cart_pole.sdf references, below the plant's limit (the rest is the feedback's)."""
CART_POLE_SDF_TRACK_HALF_LENGTH = 1.5
"""|p| <= this (m): a state bound of the references and a path constraint of the judges."""
CART_POLE_SDF_FINAL_TIME = 2.5
CART_POLE_SDF_FREE_FINAL_TIME_BOUNDS = (1.5, 4.0)
CART_POLE_SDF_TIME_WEIGHT = 200.0
"""w of the free-t_f cost integral F^2 + w t_f, in N^2 (so that t_f weighs against the effort)."""
CART_POLE_SDF_SEGMENTS = 40
CART_POLE_SDF_TRACKER_WEIGHTS = (np.diag([10.0, 10.0, 1.0, 1.0]), np.array([[0.01]]))
"""Q, R of the two-stage tracker the studies design on the cart_pole.sdf swing-up."""


def cart_pole_track_constraint() -> PathConstraint:
    """|p| <= CART_POLE_SDF_TRACK_HALF_LENGTH as h = L^2 - p^2 >= 0."""
    return PathConstraint("track", _track)


def _track(x, u):
    return [CART_POLE_SDF_TRACK_HALF_LENGTH**2 - x[0] * x[0]]


def cart_pole_sdf_swing_up(plant: Plant, free_final_time: bool) -> TrajectoryProblem:
    """``cart_pole.sdf`` (``systems.plants.cart_pole.cart_pole_sdf``): (0, 0, 0, 0) ->
    (0, pi, 0, 0) on the track, |F| <= CART_POLE_SDF_REFERENCE_FORCE_LIMIT, u(t_f) = 0,
    min integral F^2 with t_f = 2.5 s fixed, or free in [1.5, 4] with cost + w t_f."""
    big = np.array([CART_POLE_SDF_TRACK_HALF_LENGTH, 2 * np.pi, 10.0, 30.0])
    limit = CART_POLE_SDF_REFERENCE_FORCE_LIMIT
    return TrajectoryProblem(
        plant=plant, num_segments=CART_POLE_SDF_SEGMENTS, initial_state=np.zeros(4),
        goal_state=np.array([0.0, np.pi, 0.0, 0.0]), state_box=Box(-big, big),
        input_box=Box([-limit], [limit]),
        final_time=None if free_final_time else CART_POLE_SDF_FINAL_TIME,
        final_time_bounds=CART_POLE_SDF_FREE_FINAL_TIME_BOUNDS,
        time_weight=CART_POLE_SDF_TIME_WEIGHT if free_final_time else 0.0,
        final_time_guess=CART_POLE_SDF_FINAL_TIME, final_input=np.zeros(1),
        name="cart_pole_swing_up" + ("" if free_final_time else "_fixed_time"))


CART_POLE_SDF_REFERENCE_OPTIONS = MultipleShootingOptions()
"""The transcription of the reference the cart_pole.sdf tracker and tube are built on."""


def cart_pole_sdf_reference(plant: Plant, starts: int, workers: int):
    """The fixed-t_f multiple-shooting swing-up from ``starts`` seeded multi-starts (the first
    the straight line) on ``workers`` processes: deterministic for given ``starts``.

    Returns the ``solve_multistart`` outcome (``.best`` is the reference).
    """
    return solve_multistart(cart_pole_sdf_swing_up(plant, False), CART_POLE_SDF_REFERENCE_OPTIONS,
                            MultiStartOptions(starts=starts, seed=0, workers=workers))


GODDARD_SEGMENTS = 40
GODDARD_INPUT_WEIGHT = 1e-4
"""R of the Goddard problem: a small penalty on T^2 that picks one thrust on the singular arc
(the pure problem has none: its optimal thrust is bang-singular-bang); it lowers the final
altitude by less than 1e-4 (checked against COPS's optimum in tests/plants/test_goddard.py)."""
GODDARD_ALTITUDE_TARGET = 1.1
"""h_g above any reachable altitude: min (h(t_f) - h_g)^2 is then max h(t_f)."""


def goddard_problem(plant: Plant, num_segments: int = GODDARD_SEGMENTS) -> TrajectoryProblem:
    """The Goddard rocket's maximum altitude (``systems.plants.goddard``) as a problem.

    Maximizing h(t_f) is stated as minimizing Q_f (h(t_f) - h_g)^2 with h_g =
    ``GODDARD_ALTITUDE_TARGET`` unreachable (the same maximizer: the square is decreasing in
    h(t_f) below h_g) plus the integral of R T^2 with R = ``GODDARD_INPUT_WEIGHT``; t_f is
    free in [0.05, 0.5], x(0) = (1, 0, 1), m(t_f) >= m_f, the state in the plant's box.
    """
    from_state = np.array([1.0, 0.0, 1.0])
    low, high = plant.state_box.lower, plant.state_box.upper
    goal = Box([low[0], -1.0, low[2]], [2.0 * GODDARD_ALTITUDE_TARGET - low[0], 1.0, high[2]])
    return TrajectoryProblem(
        plant=plant, num_segments=num_segments, initial_state=from_state, goal_box=goal,
        input_weight=np.array([[GODDARD_INPUT_WEIGHT]]),
        final_state_weight=np.diag([1.0, 0.0, 0.0]), final_time_bounds=(0.05, 0.5),
        final_time_guess=0.2, name="goddard_max_altitude")
