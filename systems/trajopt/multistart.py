"""What a multi-start takes and returns: its options, one record per start, the result.

``solve_multistart(problem, options, MultiStartOptions(starts=K))``
(:mod:`systems.trajopt.solve`) solves from K structurally different guesses
(:func:`systems.trajopt.guess.start_guesses`) and keeps the best local optimum;
this module holds the plain data it reads and returns.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from systems.trajopt.reference import Reference
from systems.validation import integer, positive_integer, real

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
