"""Multi-start: solve from K structurally different guesses, keep the best local optimum.

``solve_multistart(problem, options, MultiStartOptions(starts=K))`` draws the
guesses of :mod:`systems.trajopt.starts` (the first one is the caller's guess
or the straight line, so the result is never worse than a single solve from
it), solves each, serially or on a process pool (``workers`` or a
``concurrent.futures.Executor``), and returns the best Reference with a record
of every start (kind, cost, t_f, status, quality). The best is the lowest cost
among the starts whose quality is not "failed" (ties: the earliest start); if
every solve raised, SolverFailedError lists their statuses. The guesses come
from one seeded Generator in the calling process and each solve is
deterministic, so the result does not depend on the number of workers.
"""

from __future__ import annotations

import logging
import multiprocessing
import pickle
from collections.abc import Callable
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from systems.errors import ParameterError, SolverFailedError
from systems.trajopt.dispatch import check_arguments, solve_once
from systems.trajopt.options import MethodOptions
from systems.trajopt.problem import TrajectoryProblem
from systems.trajopt.reference import Reference
from systems.trajopt.starts import start_guesses
from systems.validation import instance_of, integer, positive_integer, real

_log = logging.getLogger(__name__)

MAX_WORKERS = 64


@dataclass(frozen=True)
class MultiStartOptions:
    """K starts, the seed of their random draws, and where they run.

    Attributes
    ----------
    starts : int
        K >= 1 guesses (the first is the caller's guess or the straight line).
    seed : int
        Seed of the numpy Generator that draws the other guesses.
    perturbation : float
        Size of the perturbed guesses' bumps, relative to each state's span.
    workers : int
        Worker processes when no executor is given (1: in this process).
    """

    starts: int = 8
    seed: int = 0
    perturbation: float = 0.3
    workers: int = 1

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "starts", positive_integer(self.starts, "MultiStartOptions.starts"))
        set_(self, "seed", integer(self.seed, "MultiStartOptions.seed", lower=0))
        set_(self, "perturbation", real(self.perturbation, "MultiStartOptions.perturbation",
                                        lower=0.0))
        set_(self, "workers", positive_integer(self.workers, "MultiStartOptions.workers",
                                               upper=MAX_WORKERS))


@dataclass(frozen=True)
class StartRecord:
    """One start: its guess kind and what its solve returned (NaN where it raised)."""

    index: int
    kind: str
    cost: float
    t_f: float
    status: str
    quality: str
    iterations: int
    solve_s: float
    replay_error: float

    @property
    def usable(self) -> bool:
        return self.quality in ("solved", "acceptable")


START_COLUMNS = ["start", "guess", "cost", "t_f", "status", "quality", "iterations", "solve_s",
                 "replay_error"]


@dataclass(frozen=True)
class MultiStartResult:
    """The best Reference, its start index, and the record of every start."""

    best: Reference
    best_index: int
    starts: tuple[StartRecord, ...]

    def rows(self) -> list[list]:
        """One row per start, in :data:`START_COLUMNS` order."""
        return [[r.index, r.kind, r.cost, r.t_f, r.status, r.quality, r.iterations, r.solve_s,
                 r.replay_error] for r in self.starts]

    @property
    def costs(self) -> np.ndarray:
        """Costs of the usable starts (solved or acceptable)."""
        return np.array([r.cost for r in self.starts if r.usable])

    @property
    def spread(self) -> float:
        """max - min cost over the usable starts (0 with one)."""
        costs = self.costs
        return float(costs.max() - costs.min()) if costs.size else float("nan")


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
         progress: Callable[[str, int, int], None] | None):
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
    own = executor is None
    pool = executor or ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))
    futures = [pool.submit(solve_start, problem, options, guess) for _, guess in guesses]
    try:
        outcomes = []
        for i, future in enumerate(futures):
            outcomes.append(future.result())
            if progress is not None:
                progress("multi-start", i + 1, len(guesses))
        return outcomes
    except BaseException:
        for future in futures:
            future.cancel()
        raise
    finally:
        if own:
            pool.shutdown(wait=True, cancel_futures=True)


def solve_multistart(
    problem: TrajectoryProblem, options: MethodOptions | None = None,
    multistart: MultiStartOptions | None = None, guess: Reference | None = None,
    executor: Executor | None = None,
    progress: Callable[[str, int, int], None] | None = None,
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
    outcomes = _run(problem, options, guesses, executor, multistart.workers, progress)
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
    _log.info("multi-start: best start %d (%s) cost %.6g of %d", best, records[best].kind,
              records[best].cost, len(records))
    return MultiStartResult(outcomes[best][0], best, records)
