"""The paper's three trajectory problems (section 2.3), shared by the chapter 2-4 studies,
and a cart-pole swing-up beyond the paper (a 4-state plant built with the public Plant API).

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
from systems.plants import Nonlinear3D, Pendulum, Plant
from systems.trajopt import (
    CollocationOptions,
    MultiStartOptions,
    Reference,
    TrajectoryProblem,
    solve_multistart,
)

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

CARTPOLE_MASSES = (1.0, 0.1)
"""(m_c, m_p) in kg."""
CARTPOLE_LENGTH = 0.5
CARTPOLE_GRAVITY = 9.81
CARTPOLE_FORCE_LIMIT = 10.0
CARTPOLE_FINAL_TIME = 2.5
CARTPOLE_SEGMENTS = 40


def cartpole_vector_field(x, u):
    r"""The textbook cart-pole, theta = 0 hanging down, s = sin theta, c = cos theta:

    .. math::

        \ddot p = \frac{F + m_p s (l \dot\theta^2 + g c)}{m_c + m_p s^2},\qquad
        \ddot\theta = \frac{-F c - m_p l \dot\theta^2 c s - (m_c + m_p) g s}
                            {l (m_c + m_p s^2)}.

    State (p, theta, pdot, thetadot), input the force F on the cart.
    """
    m_c, m_p = CARTPOLE_MASSES
    l, g = CARTPOLE_LENGTH, CARTPOLE_GRAVITY
    s, c = np.sin(x[1]), np.cos(x[1])
    denominator = m_c + m_p * s * s
    pdd = (u[0] + m_p * s * (l * x[3] * x[3] + g * c)) / denominator
    thdd = (-u[0] * c - m_p * l * x[3] * x[3] * c * s - (m_c + m_p) * g * s) / (l * denominator)
    return [x[2], x[3], pdd, thdd]


def cartpole() -> Plant:
    """The cart-pole of :func:`cartpole_vector_field`, |F| <= 10 N, built as a user would."""
    return Plant(name="cartpole", vector_field=cartpole_vector_field,
                 state_names=("p", "theta", "pdot", "thetadot"), input_names=("F",),
                 input_box=Box([-CARTPOLE_FORCE_LIMIT], [CARTPOLE_FORCE_LIMIT]))


def cartpole_swing_up(num_segments: int = CARTPOLE_SEGMENTS, fixed_time: bool = True,
                      time_weight: float = TIME_WEIGHT) -> TrajectoryProblem:
    """(0, 0, 0, 0) -> (0, pi, 0, 0), min integral F^2, u(t_f) = 0, t_f = 2.5 s fixed
    (or free in [1, 5] with cost ``time_weight`` t_f). Beyond the paper."""
    return TrajectoryProblem(
        plant=cartpole(), num_segments=num_segments, initial_state=np.zeros(4),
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
