r"""Synthesis of a specification (``specification``) on the product abstraction x automaton.

``solve_specification`` labels every domain cell with its regions, tabulates
q' = delta(q, L(x2)) for every (q, x2), removes the avoided cells (the
specification's ``avoid`` and the abstraction's avoid cells) and solves, with the
compiled scans of ``kernels.product_game``:

- ``co_safe``: the reach fixed point on the product towards the accepting states,
  Y_0 = {(q, x2) | q in F}, Y_{i+1} = Y_i u cpre(Y_i), where

      cpre(Y) = {(q, x2) | exists u: F2(x2, u) != empty and
                 (delta(q, L(x2')), x2') in Y for every x2' in F2(x2, u)};

  value = worst-case samples to acceptance;
- ``buchi``: W = nu Z. mu Y. (F n cpre(Z)) u cpre(Y); value = worst-case samples to
  the next accepting visit.

A state x0 wins if its product state (delta(q_init, L(x0)), x0) does
(``ProductSynthesisResult.initial_winning``). The input per product state is the
lowest-ranked one attaining the value (``SynthesisOptions.input_cost``, then the
lowest index), as in ``synthesis``.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

import systems.abcd.kernels.product_game as product_game
from systems.abcd.abstraction import Abstraction
from systems.abcd.specification import Specification
from systems.abcd.synthesis import SynthesisOptions
from systems.errors import DimensionError, ParameterError
from systems.progress import ProgressCallback
from systems.validation import instance_of

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ProductSynthesisResult:
    """Winning product states, values and inputs, per automaton state and domain cell.

    Attributes
    ----------
    specification : Specification
    winning : ndarray of bool (Q, D)
    value : ndarray of int32 (Q, D)
        Worst-case samples to acceptance (co-safe) or to the next accepting visit
        (Büchi); -1 outside the winning set.
    input_index : ndarray of int32 (Q, D)
        Chosen input (-1 outside, and on the accepting states of a co-safe game).
    next_state : ndarray of int16 (Q, D)
        delta(q, L(x2)) per automaton state and domain cell.
    iterations : int
    seconds : float
    """

    specification: Specification
    winning: np.ndarray
    value: np.ndarray
    input_index: np.ndarray
    next_state: np.ndarray
    iterations: int
    seconds: float

    @property
    def num_winning(self) -> int:
        """Winning product states (q, x2)."""
        return int(np.count_nonzero(self.winning))

    @property
    def initial_winning(self) -> np.ndarray:
        """(D,) bool: domain cells x0 whose product state (delta(q_init, L(x0)), x0) wins."""
        q0 = self.next_state[self.specification.automaton.initial]
        return self.winning[q0, np.arange(q0.size)]

    @property
    def num_initial_winning(self) -> int:
        return int(np.count_nonzero(self.initial_winning))


def input_rank(options: SynthesisOptions, M: int) -> np.ndarray:
    """The rank of each input in (``input_cost``, index) order; lowest index without a cost."""
    if options.input_cost is None:
        return np.arange(M, dtype=float)
    cost = options.input_cost
    if cost.shape != (M,):
        raise DimensionError(f"SynthesisOptions.input_cost must have one finite value per input "
                             f"({M}), got shape {cost.shape}")
    rank = np.empty(M)
    rank[np.argsort(cost, kind="stable")] = np.arange(M)
    return rank


def product_table(abstraction: Abstraction, specification: Specification) -> np.ndarray:
    """(Q, D) int16: delta(q, L(x2)) for every automaton state and domain cell."""
    labels = specification.cell_labels(abstraction.grid, abstraction.domain_cells)
    table = specification.automaton.successor_table(labels, specification.names)
    return table.astype(np.int16)


def solve_specification(abstraction: Abstraction, specification: Specification,
                        options: SynthesisOptions | None = None,
                        progress: ProgressCallback | None = None) -> ProductSynthesisResult:
    """Solve the product game of ``specification`` on ``abstraction`` (module docstring).

    Raises
    ------
    ParameterError
        If no accepting product state lies outside the avoided cells.
    """
    start = time.perf_counter()
    instance_of(abstraction, "solve_specification: abstraction", Abstraction)
    instance_of(specification, "solve_specification: specification", Specification)
    options = SynthesisOptions() if options is None else instance_of(
        options, "solve_specification: options", SynthesisOptions)
    automaton = specification.automaton
    Q, D = automaton.num_states, abstraction.num_cells
    table = product_table(abstraction, specification)
    avoided = specification.avoid_mask(abstraction.grid)[abstraction.domain_cells]
    blocked = np.repeat((avoided | abstraction.avoid_cells)[None, :], Q, axis=0)
    accepting = automaton.accepting_mask()
    goal = np.repeat(accepting[:, None], D, axis=1) & ~blocked
    if not goal.any():
        raise ParameterError("solve_specification: every accepting product state is avoided "
                             "(no domain cell outside the avoid set); shrink the avoid regions")
    game = product_game.ProductGame(abstraction, table, blocked,
                                    input_rank(options, abstraction.num_inputs),
                                    options.memory_limit_bytes)
    if specification.condition == "co_safe":
        won, value, choice, iterations = product_game.reach(game, goal, blocked, progress)
    else:
        won, value, choice, iterations = product_game.buchi(game, accepting, progress)
    result = ProductSynthesisResult(specification, won, value, choice, table, iterations,
                                    time.perf_counter() - start)
    _log.info("%s (%s): %d of %d product states win, %d initial cells, %d iterations, %.3f s",
              specification.description, specification.condition, result.num_winning, Q * D,
              result.num_initial_winning, iterations, result.seconds)
    return result
