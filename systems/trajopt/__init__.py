"""Trajectory optimization (chapter 2): problems, methods, and the Reference they return.

``solve_trajectory(problem, options, guess)`` runs the method that the type of
``options`` selects: Hermite-Simpson collocation (first-order-hold input as in
Drake's DirectCollocation, or OptimTraj's midpoint input), orthogonal
(Legendre-Gauss / Radau) collocation of degree D, direct multiple shooting or
direct single shooting; without a guess it solves from the straight line and the held start
and keeps the better (``solve_default_starts``). Each returns a :class:`Reference` with its replay
error and its quality verdict (solved / acceptable / failed). Multi-start
(``solve_multistart``) keeps the best of several local optima; ``refine_mesh``
grows N until the replay error meets a tolerance.
"""

from systems.trajopt.guess import guess_from_samples, held_start, straight_line
from systems.trajopt.hermite_simpson_collocation import solve_collocation
from systems.trajopt.multistart import (
    START_COLUMNS,
    MultiStartOptions,
    MultiStartResult,
    StartRecord,
)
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
from systems.trajopt.path_check import PathViolation, path_violations
from systems.trajopt.problem import PathConstraint, TrajectoryProblem, circular_obstacle
from systems.trajopt.reference import QUALITIES, Reference
from systems.trajopt.reference_gate import ALLOW_FLAG, check_quality, check_reference_quality
from systems.trajopt.refine import RefinementOptions, RefinementResult, refine_mesh
from systems.trajopt.replay import ReplayResult, replay, with_replay
from systems.trajopt.solve import solve_default_starts, solve_multistart, solve_trajectory

__all__ = [
    "ALLOW_FLAG",
    "COLLOCATION_POINTS",
    "METHOD_NAMES",
    "QUALITIES",
    "SOLVER_NAMES",
    "START_COLUMNS",
    "CollocationOptions",
    "MultiStartOptions",
    "MultiStartResult",
    "MultipleShootingOptions",
    "OrthogonalCollocationOptions",
    "PathConstraint",
    "PathViolation",
    "Reference",
    "RefinementOptions",
    "RefinementResult",
    "ReplayResult",
    "SingleShootingOptions",
    "SolverOptions",
    "StartRecord",
    "TrajectoryProblem",
    "check_quality",
    "check_reference_quality",
    "circular_obstacle",
    "guess_from_samples",
    "held_start",
    "path_violations",
    "refine_mesh",
    "replay",
    "solve_collocation",
    "solve_default_starts",
    "solve_multistart",
    "solve_trajectory",
    "straight_line",
    "with_replay",
]
