r"""A SNOPT solve that ends short of "solved", retried once with short first steps.

SNOPT's "Major step limit" (default 2) bounds the first line-search step relative to the size
of the variables. On a plant with fast growth in a state (the paper's 3-state system has
:math:`\dot x_3 = e^{x_2} + u - 1`) the long first steps from a cold guess land where the
defects are huge, and SNOPT stops infeasible (Radau D = 3 on the free-t_f transfer) or in a
local optimum whose replay misses the tolerance (Hermite-Simpson there, replay error 0.19
against 0.14, at t_f = 11.9). With the limit :data:`RETRY_STEP_LIMIT` both reach the
t_f = 9.79 optimum, "solved".

:func:`solve_with_retry` runs a solve from the straight line. If it raised SolverFailedError
as infeasible (not at an iteration or time limit), or returned a reference of quality
"acceptable" or "failed", and the solver is SNOPT with a larger step limit, it solves once
more with the limit
:data:`RETRY_STEP_LIMIT` from the same guess and returns the retry when it is of better
quality (or the first raised). A reference that is "solved" the first time is returned
untouched, so the retry costs time only where the first solve fell short.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable

from systems.errors import SolverFailedError
from systems.trajopt.reference import QUALITIES, Reference

_log = logging.getLogger(__name__)

RETRY_STEP_LIMIT = 0.1
"""SNOPT's "Major step limit" of the retry."""


def retry_options(options):
    """``options`` with SNOPT's major step limit :data:`RETRY_STEP_LIMIT`, or None when the
    solver is not SNOPT or its limit is already at most that."""
    solver = options.solver
    if solver.solver != "snopt" or solver.snopt_major_step_limit <= RETRY_STEP_LIMIT:
        return None
    return dataclasses.replace(options, solver=dataclasses.replace(
        solver, snopt_major_step_limit=RETRY_STEP_LIMIT))


COLD_GUESSES = ("straight_line_guess",)
"""``Reference.method`` of the guesses a solve is retried from (None is the straight line):
a warm start is near an optimum already, and what it misses is the mesh's, not the steps'."""


def solve_with_retry(solve: Callable[..., Reference], problem, options,
                     guess: Reference | None) -> Reference:
    """``solve(problem, options, guess)``, retried as the module docstring says (only from a
    cold guess, :data:`COLD_GUESSES`)."""
    cold = guess is None or guess.method in COLD_GUESSES
    retry = retry_options(options) if cold else None
    try:
        first = solve(problem, options, guess)
    except SolverFailedError as error:
        if retry is None or "Infeasible" not in error.status:
            raise  # an iteration or time limit is no symptom of long first steps
        _log.info("%s: %s; retried with SNOPT's major step limit %g", problem.name,
                  error.status, RETRY_STEP_LIMIT)
        try:
            return solve(problem, retry, guess)
        except SolverFailedError:
            raise error from None
    if retry is None or first.quality == "solved":
        return first
    try:
        second = solve(problem, retry, guess)
    except SolverFailedError:
        return first
    _log.info("%s: %s reference retried with SNOPT's major step limit %g: %s", problem.name,
              first.quality, RETRY_STEP_LIMIT, second.quality)
    return second if QUALITIES.index(second.quality) < QUALITIES.index(first.quality) else first
