"""The one entry point for every method: ``solve_trajectory(problem, options, guess)``.

The type of ``options`` selects the method. A solve that does not succeed
raises :class:`SolverFailedError` with the solver status and the names of the
violated constraints; a solve that succeeds returns a Reference whose
``quality`` says how far to trust it (:mod:`systems.trajopt.quality`).
Multi-start and mesh refinement build on this function
(:mod:`systems.trajopt.multistart`, :mod:`systems.trajopt.refine`).
"""

from __future__ import annotations

from systems.trajopt.collocation import solve_collocation
from systems.trajopt.options import (
    CollocationOptions,
    MethodOptions,
    MultipleShootingOptions,
    OrthogonalCollocationOptions,
    SingleShootingOptions,
    check_method_options,
)
from systems.trajopt.orthogonal import solve_orthogonal_collocation
from systems.trajopt.problem import TrajectoryProblem
from systems.trajopt.reference import Reference
from systems.trajopt.shooting import solve_multiple_shooting
from systems.trajopt.single_shooting import solve_single_shooting
from systems.validation import instance_of


def solve_trajectory(
    problem: TrajectoryProblem, options: MethodOptions | None = None,
    guess: Reference | None = None,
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

    Returns
    -------
    Reference
        With ``quality`` "solved" or "acceptable" (a solver exit that is not a
        clean success, a replay error above the tolerance, or a path constraint
        violated between constraint points; ``quality_detail`` says which).

    Raises
    ------
    SolverFailedError
        The solver did not succeed (status and violated constraints attached).
    ParameterError
        Bad arguments, or a program above ``SolverOptions.max_variables``.
    """
    instance_of(problem, "solve_trajectory: problem", TrajectoryProblem)
    options = CollocationOptions() if options is None else options
    check_method_options(options)
    if guess is not None:
        instance_of(guess, "solve_trajectory: guess", Reference,
                    fix="build one with guess_from_samples(times, states, inputs)")
    if isinstance(options, CollocationOptions):
        return solve_collocation(problem, options, guess)
    if isinstance(options, OrthogonalCollocationOptions):
        return solve_orthogonal_collocation(problem, options, guess)
    if isinstance(options, MultipleShootingOptions):
        return solve_multiple_shooting(problem, options, guess)
    single: SingleShootingOptions = options
    return solve_single_shooting(problem, single, guess)
