"""One solve by the method that the type of the options selects: ``solve_once``.

A solve that does not succeed raises :class:`SolverFailedError` with the solver
status and the names of the violated constraints; a solve that succeeds returns
a Reference whose ``quality`` says how far to trust it
(:mod:`systems.trajopt.quality`). Multi-start and mesh refinement
(:mod:`systems.trajopt.multistart`, :mod:`systems.trajopt.refine`) build on this
function; :func:`systems.trajopt.solve.solve_trajectory` is the public entry point.
"""

from __future__ import annotations

from systems.errors import DimensionError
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


def check_arguments(problem, options, guess) -> None:
    """Typed errors for a problem, options or guess of the wrong type (before any work)."""
    instance_of(problem, "solve_trajectory: problem", TrajectoryProblem)
    if options is not None:
        check_method_options(options)
    if guess is not None:
        instance_of(guess, "solve_trajectory: guess", Reference,
                    fix="build one with guess_from_samples(times, states, inputs)")
        if guess.num_states != problem.n or guess.num_inputs != problem.m:
            raise DimensionError(
                f"solve_trajectory: guess is (n, m) = ({guess.num_states}, {guess.num_inputs}); "
                f"the problem needs ({problem.n}, {problem.m})")


def solve_once(
    problem: TrajectoryProblem, options: MethodOptions | None = None,
    guess: Reference | None = None,
) -> Reference:
    """Solve ``problem`` once by the method that ``options`` selects (default: collocation).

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
    check_arguments(problem, options, guess)
    options = CollocationOptions() if options is None else options
    if isinstance(options, CollocationOptions):
        return solve_collocation(problem, options, guess)
    if isinstance(options, OrthogonalCollocationOptions):
        return solve_orthogonal_collocation(problem, options, guess)
    if isinstance(options, MultipleShootingOptions):
        return solve_multiple_shooting(problem, options, guess)
    single: SingleShootingOptions = options
    return solve_single_shooting(problem, single, guess)
