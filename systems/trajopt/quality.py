r"""The quality verdict of a Reference: solved, acceptable or failed, and why.

A reference is judged on three things, and its verdict is the worst of them:

1. the NLP solver's exit (:func:`systems.trajopt.transcription.solver_verdict`):
   SNOPT info 1 / IPOPT "Success" are solved; SNOPT info 3 ("requested
   accuracy could not be achieved") and IPOPT's acceptable point are
   acceptable;
2. the open-loop replay error :math:`e = |x(t_f) - x_g|_2` (the plant
   simulated under u_ref, :mod:`systems.trajopt.replay`) against tolerances
   scaled to the size of the trajectory in state space,

   .. math::

       s = \big\| \max_t x(t) - \min_t x(t) \big\|_2 \quad(\text{componentwise over the knots}),
       \qquad e \le \rho_{ok}\, s \Rightarrow \text{solved},\quad
       e \le \rho_{fail}\, s \Rightarrow \text{acceptable},\quad\text{else failed},

   with :math:`\rho_{ok}` = ``SolverOptions.replay_tolerance`` and
   :math:`\rho_{fail}` = ``SolverOptions.replay_failure`` (defaults 2 % and
   20 %; s is taken as 1 when nothing moves);
3. the path constraints h(x, u) >= 0 on a dense sampling of x_ref, u_ref and
   of the replay (:mod:`systems.trajopt.path_check`): the transcriptions
   impose them only at their constraint points, so a violation between them
   makes the reference acceptable (not failed), with the fix in the detail.
"""

from __future__ import annotations

import numpy as np

from systems.trajopt.options import SolverOptions
from systems.trajopt.path_check import PATH_TOLERANCE, path_violations
from systems.trajopt.path_check import worst_violation as worst_path_violation
from systems.trajopt.problem import TrajectoryProblem
from systems.trajopt.reference import QUALITIES, Reference
from systems.trajopt.replay import ReplayResult

_RANK = {q: i for i, q in enumerate(QUALITIES)}


def worst(*verdicts: str) -> str:
    """The worst of some verdicts (solved < acceptable < failed)."""
    return max(verdicts, key=_RANK.__getitem__)


def state_scale(reference: Reference) -> float:
    """s of the module docstring: the 2-norm of the per-state range of the knots (1 if 0)."""
    spread = np.ptp(reference.states, axis=1)
    scale = float(np.linalg.norm(spread))
    return scale if scale > 0 else 1.0


def replay_verdict(error: float, scale: float, options: SolverOptions) -> tuple[str, float]:
    """(verdict, tolerance) of a replay error against the scaled tolerances."""
    tolerance = options.replay_tolerance * scale
    if not np.isfinite(error):
        return "failed", tolerance
    if error <= tolerance:
        return "solved", tolerance
    if error <= options.replay_failure * scale:
        return "acceptable", tolerance
    return "failed", tolerance


def assess(reference: Reference, problem: TrajectoryProblem, solver: str,
           options: SolverOptions, replay: ReplayResult | None = None) -> Reference:
    """``reference`` with ``quality``, ``quality_detail``, ``replay_tolerance`` and
    ``path_violation`` filled in (see the module docstring).

    ``solver`` is the solver's own verdict; ``replay`` the open-loop replay
    whose final error the reference carries (its states are path-checked too).
    """
    scale = state_scale(reference)
    replayed, tolerance = replay_verdict(reference.replay_final_error, scale, options)
    details = []
    if solver != "solved":
        details.append(f"solver: {reference.status} (optimality not certified)")
    if replayed != "solved":
        details.append(
            f"replay |x(t_f) - goal| = {reference.replay_final_error:.3g} exceeds "
            f"{options.replay_tolerance:g} x state range {scale:.3g} = {tolerance:.3g}"
            + (f" (failure above {options.replay_failure * scale:.3g})" if replayed == "failed"
               else "") + "; refine the mesh (refine_mesh) or use a higher-order method")
    violations = path_violations(reference, problem,
                                 None if replay is None else replay.times,
                                 None if replay is None else replay.simulated_states)
    worst_violation = worst_path_violation(violations)
    path = "solved"
    if worst_violation > PATH_TOLERANCE:
        path = "acceptable"
        v = max(violations, key=lambda item: item.violation)
        details.append(
            f"path constraint {v.name} violated by {v.violation:.3g} (h = {v.value:.3g}) at "
            f"t = {v.time:.4g} on the {v.on} between constraint points; impose it at more "
            "points (TrajectoryProblem.path_points_per_segment)")
    verdict = worst(solver, replayed, path)
    return reference.with_diagnostics(
        quality=verdict, quality_detail="; ".join(details) if details else "all checks passed",
        replay_tolerance=tolerance,
        path_violation=worst_violation if problem.path_constraints else float("nan"))
