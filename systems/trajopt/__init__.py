"""Trajectory optimization (chapter 2): problems, methods, and the Reference they return.

``solve_trajectory(problem, options, guess)`` runs the method that the type of
``options`` selects: Drake's Hermite-Simpson DirectCollocation, orthogonal
(Legendre-Gauss / Radau) collocation of degree D, direct multiple shooting or
direct single shooting. Each returns a :class:`Reference` with its replay error.
"""

from systems.trajopt.collocation import solve_collocation
from systems.trajopt.guess import guess_from_samples, straight_line
from systems.trajopt.options import (
    COLLOCATION_POINTS,
    METHOD_NAMES,
    SOLVER_NAMES,
    CollocationOptions,
    MultipleShootingOptions,
    OrthogonalCollocationOptions,
    SingleShootingOptions,
    SolverOptions,
)
from systems.trajopt.problem import PathConstraint, TrajectoryProblem, circular_obstacle
from systems.trajopt.reference import Reference
from systems.trajopt.replay import ReplayResult, replay, with_replay
from systems.trajopt.solve import solve_trajectory

__all__ = [
    "COLLOCATION_POINTS",
    "METHOD_NAMES",
    "SOLVER_NAMES",
    "CollocationOptions",
    "MultipleShootingOptions",
    "OrthogonalCollocationOptions",
    "PathConstraint",
    "Reference",
    "ReplayResult",
    "SingleShootingOptions",
    "SolverOptions",
    "TrajectoryProblem",
    "circular_obstacle",
    "guess_from_samples",
    "replay",
    "solve_collocation",
    "solve_trajectory",
    "straight_line",
    "with_replay",
]
