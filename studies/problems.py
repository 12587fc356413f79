"""The paper's three trajectory problems (section 2.3), shared by the chapter 2-4 studies.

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
from collections.abc import Callable

import numpy as np

from systems.errors import ParameterError, SolverFailedError
from systems.plants import Nonlinear3D, Pendulum
from systems.trajopt import Reference, TrajectoryProblem, solve_trajectory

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


def make_problem(name: str, num_segments: int = NUM_SEGMENTS,
                 fixed_time: bool = False) -> TrajectoryProblem:
    """One of :data:`PROBLEMS` by name."""
    if name not in PROBLEMS:
        raise ParameterError(f"unknown problem {name!r}; valid names are {sorted(PROBLEMS)}")
    return PROBLEMS[name](num_segments=num_segments, fixed_time=fixed_time)


GOAL_INPUT = 0.0
"""u_f of every paper goal: (pi, 0) and (0, 0, 0) are equilibria with u = 0."""


def paper_reference(name: str, num_segments: int = NUM_SEGMENTS,
                    fixed_time: bool = False) -> Reference:
    """The reference of one paper problem by the default method (collocation, SNOPT), ending
    at the goal equilibrium (x_f, u_f = 0), so that the tracker's law is continuous at t_f.

    This is the reference the chapter-3 and chapter-4 studies track; chapter 2 compares the
    methods without the terminal-input constraint. Raises SolverFailedError if the solve
    fails (it never returns a bad reference).
    """
    problem = make_problem(name, num_segments, fixed_time)
    problem = dataclasses.replace(problem, final_input=np.full(problem.m, GOAL_INPUT))
    reference = solve_trajectory(problem)
    if not np.isfinite(reference.replay_final_error):
        raise SolverFailedError(f"paper_reference({name!r}): replay failed", reference.status)
    return reference
