"""Mesh refinement: re-solve on more segments, warm-started, until the replay error is small.

The replay error |x(t_f) - x_g| of a reference (the plant simulated open-loop
under u_ref) falls with the number of segments N at the order of the method
(Hermite-Simpson O(h^4) per step, Legendre D = 3 O(h^6)), but an unstable plant
amplifies it along the horizon. :func:`refine_mesh` solves at N, and while the
error exceeds ``tolerance`` multiplies N by ``growth`` and re-solves from the
previous reference (resampled onto the finer grid). It stops at ``max_segments``
and says so (``reached`` False) instead of returning a silently coarse result.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace

from systems.trajopt.options import MethodOptions
from systems.trajopt.problem import TrajectoryProblem
from systems.trajopt.reference import Reference
from systems.trajopt.solve import check_arguments, solve_once
from systems.validation import instance_of, positive_integer, positive_real, real

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RefinementOptions:
    """Target replay error (in the units of the state, 2-norm) and how N may grow."""

    tolerance: float = 1e-3
    max_segments: int = 640
    growth: float = 2.0

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "tolerance", positive_real(self.tolerance, "RefinementOptions.tolerance"))
        set_(self, "max_segments", positive_integer(self.max_segments,
                                                    "RefinementOptions.max_segments"))
        set_(self, "growth", real(self.growth, "RefinementOptions.growth", lower=1.0,
                                  lower_open=True, upper=16.0))


@dataclass(frozen=True)
class RefinementStep:
    num_segments: int
    replay_error: float
    cost: float
    quality: str
    iterations: int
    solve_s: float


@dataclass(frozen=True)
class RefinementResult:
    """The last reference, every step, and whether the tolerance was reached."""

    reference: Reference
    steps: tuple[RefinementStep, ...]
    reached: bool
    tolerance: float

    @property
    def num_segments(self) -> int:
        return self.steps[-1].num_segments


def _step(problem: TrajectoryProblem, reference: Reference) -> RefinementStep:
    return RefinementStep(problem.num_segments, reference.replay_final_error, reference.cost,
                          reference.quality, reference.iterations, reference.solve_s)


def refine_mesh(problem: TrajectoryProblem, options: MethodOptions | None = None,
                refinement: RefinementOptions | None = None,
                guess: Reference | None = None) -> RefinementResult:
    """Solve with N = problem.num_segments, then N * growth, ... until the replay error is at
    most ``refinement.tolerance`` or N would exceed ``refinement.max_segments``."""
    check_arguments(problem, options, guess)
    refinement = RefinementOptions() if refinement is None else refinement
    instance_of(refinement, "refine_mesh: refinement", RefinementOptions)
    reference = solve_once(problem, options, guess)
    steps = [_step(problem, reference)]
    while reference.replay_final_error > refinement.tolerance:
        N = math.ceil(problem.num_segments * refinement.growth)
        if N > refinement.max_segments:
            _log.warning("refine_mesh: replay error %.3g above %.3g at N = %d (max_segments %d)",
                         reference.replay_final_error, refinement.tolerance,
                         problem.num_segments, refinement.max_segments)
            return RefinementResult(reference, tuple(steps), False, refinement.tolerance)
        problem = replace(problem, num_segments=N)
        reference = solve_once(problem, options, reference)
        steps.append(_step(problem, reference))
    return RefinementResult(reference, tuple(steps), True, refinement.tolerance)
