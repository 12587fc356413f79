"""The one entry point for every method: ``solve_trajectory(problem, options, guess)``.

The type of ``options`` selects the method (:mod:`systems.trajopt.dispatch`);
``multistart`` solves from several guesses and returns the best local optimum
(:mod:`systems.trajopt.multistart`, whose ``solve_multistart`` also returns the
table of all starts). Mesh refinement is :func:`systems.trajopt.refine.refine_mesh`.
"""

from __future__ import annotations

from concurrent.futures import Executor

from systems.trajopt.dispatch import solve_once
from systems.trajopt.multistart import MultiStartOptions, solve_multistart
from systems.trajopt.options import MethodOptions
from systems.trajopt.problem import TrajectoryProblem
from systems.trajopt.reference import Reference


def solve_trajectory(
    problem: TrajectoryProblem, options: MethodOptions | None = None,
    guess: Reference | None = None, multistart: MultiStartOptions | None = None,
    executor: Executor | None = None,
) -> Reference:
    """Solve ``problem`` by the method that ``options`` selects (default: collocation, SNOPT).

    Parameters
    ----------
    problem : TrajectoryProblem
    options : CollocationOptions | OrthogonalCollocationOptions |
        MultipleShootingOptions | SingleShootingOptions
    guess : Reference, optional
        Initial guess or warm start, resampled onto the method's grid; default
        the straight line from the start to the goal (``guess.straight_line``).
    multistart : MultiStartOptions, optional
        Solve from ``multistart.starts`` guesses (the first is ``guess``) and
        return the best; ``executor`` (or ``multistart.workers``) runs them.

    Returns
    -------
    Reference
        With ``quality`` "solved", "acceptable" (a solver exit that is not a
        clean success, a replay error above the tolerance, or a path constraint
        violated between constraint points; ``quality_detail`` says which) or
        "failed" (a replay error above ``SolverOptions.replay_failure``).

    Raises
    ------
    SolverFailedError
        The solver did not succeed (status and violated constraints attached).
    ParameterError
        Bad arguments, or a program above ``SolverOptions.max_variables``.
    """
    if multistart is None and executor is None:
        return solve_once(problem, options, guess)
    return solve_multistart(problem, options, multistart, guess, executor).best
