"""Every way to solve a problem: once by the method the options select, or from K starts.

``solve_trajectory(problem, options, guess)`` is the one public entry point: the type of
``options`` selects the method (:func:`solve_once`). Without a guess it solves from the two
default starts (:func:`solve_default_starts`): the straight line and the held start
(:func:`systems.trajopt.guess.held_start`), and keeps the better, since on swing-ups the two
land in different basins (the cart-pole's 50.1 and 34.05 optima with Hermite-Simpson) and on
the paper's problems the straight line's optimum is kept. With ``multistart`` (or a guess and
an ``executor``) it solves from several guesses and returns the best local optimum
(:func:`solve_multistart`, which also returns the record of every start; its options and
records are :mod:`systems.trajopt.multistart`). Mesh refinement
(:func:`systems.trajopt.refine.refine_mesh`) builds on :func:`solve_once`.

A solve that does not succeed raises :class:`SolverFailedError` with the solver
status and the names of the violated constraints; a solve that succeeds returns
a Reference whose ``quality`` says how far to trust it
(:mod:`systems.trajopt.quality`).

Multi-start draws the guesses of :func:`systems.trajopt.guess.start_guesses` (the first one
is the caller's guess or the straight line, so the result is never worse than a single solve
from it), solves each, serially or on a process pool (``workers`` or a
``concurrent.futures.Executor``), and returns the best Reference with a record of every start
(kind, cost, t_f, status, quality). The best is the lowest cost among the starts whose quality
is not "failed" (ties: the earliest start); if every solve raised, SolverFailedError lists
their statuses. The guesses come from one seeded Generator in the calling process and each
solve is deterministic, so the result does not depend on the number of workers.

The worker processes (``workers`` > 1, no executor) are forked from a fork server, never from
the caller (which may run threads), and are kept for the next multi-start
(systems/process_pools.py); a script that uses them must guard its top level with
``if __name__ == "__main__":``, or it is refused with an ExecutorStartError saying so.
"""

from __future__ import annotations

import dataclasses
import logging
import pickle
import time
from concurrent.futures import Executor
from concurrent.futures.process import BrokenProcessPool
from functools import partial

import numpy as np

from systems.errors import DimensionError, ExecutorStartError, ParameterError, SolverFailedError
from systems.process_pools import (
    LivePool,
    acquire,
    die_with_parent,
    give_back,
    preload,
    worker_context,
)
from systems.progress import ProgressCallback
from systems.trajopt.guess import held_start, start_guesses, straight_line
from systems.trajopt.hermite_simpson_collocation import solve_collocation
from systems.trajopt.multiple_shooting import solve_multiple_shooting
from systems.trajopt.multistart import MultiStartOptions, MultiStartResult, StartRecord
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
from systems.trajopt.reference import QUALITIES, Reference
from systems.trajopt.short_steps import solve_with_retry
from systems.trajopt.single_shooting import solve_single_shooting
from systems.validation import instance_of

_log = logging.getLogger(__name__)

START_METHOD = "forkserver"
"""How multi-start workers start: forked from a fork server that has imported this module."""
preload(("systems.trajopt.solve",))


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
    check_arguments(problem, options, guess)
    options = CollocationOptions() if options is None else options
    if multistart is None and guess is None:
        return solve_default_starts(problem, options, executor).best
    if multistart is None and executor is None:
        return solve_with_retry(solve_once, problem, options, guess)
    return solve_multistart(problem, options, multistart, guess, executor).best


def solve_default_starts(problem: TrajectoryProblem, options: MethodOptions | None = None,
                         executor: Executor | None = None) -> MultiStartResult:
    """The default of :func:`solve_trajectory` without a guess: solve from the straight line
    (start 0, ``"first"``) and from the held start (start 1, ``"held"``), in this process or
    on ``executor``, and keep the straight line's solve unless it failed or the held start's
    is of no worse quality ("solved" < "acceptable" < "failed") and lower in cost by more than
    :data:`SAME_OPTIMUM` (one optimum reached twice gives the straight line's solve).

    The result is never worse than the straight line's alone (it is one of the starts), and
    a problem on which the straight line's solve raises is solved when the held start's
    succeeds. In this process the held start runs after the straight line under
    :func:`held_budget` (an iteration limit of twice the straight line's iterations, so the
    call costs about three solves at most) and the straight line's solve gets the short-step
retry (:mod:`systems.trajopt.short_steps`); on ``executor`` both run at once, plain.

    Raises
    ------
    SolverFailedError
        Both starts failed: the straight line's own error (status, violated constraints).
    """
    check_arguments(problem, options, None)
    guesses = [("first", straight_line(problem)), ("held", held_start(problem))]
    if executor is not None:
        instance_of(executor, "solve_trajectory: executor", Executor)
        outcomes = _run(problem, options, guesses, executor, 1, None)
        return _prefer_line(_best_of(guesses, outcomes), outcomes[0][0])
    options = CollocationOptions() if options is None else options
    outcomes, errors = [], []
    start = time.perf_counter()
    for i, (_, guess) in enumerate(guesses):
        try:
            solve = solve_once if i else partial(solve_with_retry, solve_once)
            outcomes.append((solve(problem, options, guess), ""))
        except SolverFailedError as error:
            errors.append(error)
            outcomes.append((None, error.status or str(error)))
        options = held_budget(options, outcomes[0][0], time.perf_counter() - start)
    if len(errors) == len(guesses):
        _log.info("the held start failed too: %s", outcomes[1][1])
        raise errors[0]
    return _prefer_line(_best_of(guesses, outcomes), outcomes[0][0])


SAME_OPTIMUM = 1e-6
"""The held start replaces the straight line's optimum only if lower by more than this,
relative to max(1, |cost|): on one optimum the default returns the straight line's solve."""


def _prefer_line(result: MultiStartResult, line: Reference | None) -> MultiStartResult:
    """The straight line's solve unless the held start's is of no worse quality and lower in
    cost by more than :data:`SAME_OPTIMUM` (or the straight line's failed)."""
    first, best = result.starts[0], result.starts[result.best_index]
    if result.best_index == 0 or line is None or not first.usable:
        return result
    better = best.cost < first.cost - SAME_OPTIMUM * max(1.0, abs(first.cost))
    if better and QUALITIES.index(best.quality) <= QUALITIES.index(first.quality):
        return result
    return MultiStartResult(line, 0, result.starts)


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


def solve_start(problem: TrajectoryProblem, options: MethodOptions | None,
                guess: Reference) -> tuple[Reference | None, str]:
    """One start (a module-level function, so process pools can run it): (reference, "") or
    (None, status) when the solver failed."""
    try:
        return solve_once(problem, options, guess), ""
    except SolverFailedError as error:
        return None, error.status or str(error)


def _record(index: int, kind: str, reference: Reference | None, status: str) -> StartRecord:
    if reference is None:
        nan = float("nan")
        return StartRecord(index, kind, nan, nan, status, "failed", -1, nan, nan)
    return StartRecord(index, kind, reference.cost, reference.t_f, reference.status,
                       reference.quality, reference.iterations, reference.solve_s,
                       reference.replay_final_error)


def _run(problem, options, guesses, executor: Executor | None, workers: int,
         progress: ProgressCallback | None):
    if executor is None and workers == 1:
        outcomes = []
        for i, (_, guess) in enumerate(guesses):
            if progress is not None:
                progress("multi-start", i, len(guesses))
            outcomes.append(solve_start(problem, options, guess))
        return outcomes
    try:
        pickle.dumps((problem, options))
    except (pickle.PicklingError, TypeError, AttributeError) as error:
        raise ParameterError(
            f"solve_multistart: the problem cannot be sent to worker processes ({error}); "
            "define its plant and path-constraint functions at module level, or use "
            "workers=1") from None
    key = ("multi-start", START_METHOD, workers)
    pool = None if executor is not None else acquire(
        key, lambda: LivePool(worker_context(START_METHOD), workers, die_with_parent))
    submit = executor.submit if pool is None else pool.executor.submit
    futures = [submit(solve_start, problem, options, guess) for _, guess in guesses]
    try:
        outcomes = []
        for i, future in enumerate(futures):
            outcomes.append(future.result())
            if progress is not None:
                progress("multi-start", i + 1, len(guesses))
    except BrokenProcessPool:
        pool.shutdown()
        raise ExecutorStartError(
            "solve_multistart: its worker processes died (their own error is on stderr). Each "
            "worker imports the main script again: guard its top-level code with `if __name__ "
            "== \"__main__\":`, or use MultiStartOptions(workers=1)") from None
    except BaseException:
        for future in futures:
            future.cancel()
        if pool is not None:
            pool.shutdown()
        raise
    if pool is not None:
        give_back(key, pool)
    return outcomes


def solve_multistart(
    problem: TrajectoryProblem, options: MethodOptions | None = None,
    multistart: MultiStartOptions | None = None, guess: Reference | None = None,
    executor: Executor | None = None,
    progress: ProgressCallback | None = None,
) -> MultiStartResult:
    """Solve from ``multistart.starts`` guesses and keep the best (see the module docstring).

    Raises
    ------
    SolverFailedError
        Every start failed (their statuses are in the message).
    """
    check_arguments(problem, options, guess)
    multistart = MultiStartOptions() if multistart is None else multistart
    instance_of(multistart, "solve_multistart: multistart", MultiStartOptions)
    if executor is not None:
        instance_of(executor, "solve_multistart: executor", Executor)
    rng = np.random.default_rng(multistart.seed)
    guesses = start_guesses(problem, multistart.starts, rng, guess, multistart.perturbation)
    return _best_of(guesses, _run(problem, options, guesses, executor, multistart.workers,
                                  progress))


HELD_ITERATIONS = (2, 30)
"""The held start's iteration limit after a straight-line solve of k iterations:
max(2 k, 30) (never above the caller's ``max_iterations``)."""
HELD_TIME = (2.0, 1.0)
"""The held start's time limit after a straight-line solve that raised in s seconds:
max(2 s, 1 s) (never above the caller's ``time_limit_s``)."""


def held_budget(options: MethodOptions, line: Reference | None, line_s: float) -> MethodOptions:
    """``options`` for the held start, capped so that the default costs about 3 straight-line
    solves at most: :data:`HELD_ITERATIONS` after a solve that counted its iterations (the
    same limit on every machine), else :data:`HELD_TIME` of the straight line's wall time."""
    solver = options.solver
    if line is not None and line.iterations >= 0:
        factor, floor = HELD_ITERATIONS
        limit = min(solver.max_iterations, max(factor * line.iterations, floor))
        solver = dataclasses.replace(solver, max_iterations=limit)
    else:
        factor, floor = HELD_TIME
        limit = max(factor * line_s, floor)
        if solver.time_limit_s is not None:
            limit = min(limit, solver.time_limit_s)
        solver = dataclasses.replace(solver, time_limit_s=limit)
    return dataclasses.replace(options, solver=solver)


def _best_of(guesses, outcomes) -> MultiStartResult:
    """The best start of the module docstring's rule, with the record of every start."""
    records = tuple(_record(i, kind, ref, status)
                    for i, ((kind, _), (ref, status)) in enumerate(zip(guesses, outcomes,
                                                                       strict=True)))
    solved = [i for i, (ref, _) in enumerate(outcomes) if ref is not None]
    if not solved:
        statuses = "; ".join(f"start {r.index} ({r.kind}): {r.status}" for r in records)
        raise SolverFailedError(f"solve_multistart: every start failed: {statuses}",
                                status=records[0].status)
    usable = [i for i in solved if records[i].usable] or solved
    best = min(usable, key=lambda i: (records[i].cost, i))
    _log.info("best start %d (%s) cost %.6g of %d", best, records[best].kind,
              records[best].cost, len(records))
    return MultiStartResult(outcomes[best][0], best, records)
