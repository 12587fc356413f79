r"""Controller synthesis on the abstraction: reachability, reach-avoid, safety.

Reachability (paper Algorithm 5, the fixed point of eq. 4.1.26-4.1.27):

    Y_0 = Z2,   Y_{i+1} = pre(Y_i) u Z2,   pre(Y) = {x2 | exists u: F2(x2, u) != empty,
                                                         F2(x2, u) subset of Y},

computed level by level: the cells first added at step i have worst-case
value V = i (steps to the goal under the worst disturbance), exactly SCOTS's
Dijkstra-style ``solve_reachability_game`` value (its M(x, u) is the largest V
over the post, V(x) = 1 + min_u M(x, u)). A cell's input is the first input
(lowest index) that attains its value.

Instead of predecessor lists, each step asks "is the post box inside Y_i?"
with a summed-area table of the complement of Y_i (``boxcount``), and only
for the cells near the cells added in the previous step: a post can newly
fit in Y_i only if it meets them, and posts lie within
``[offset_min, offset_max]`` of their source, so a box dilation of the new
cells bounds the candidates.

Reach-avoid: the same with the avoid cells removed from the game (they are
never won, and their own transitions are unusable), as SCOTS does through
``compute_gb(..., avoid)``.

Safety / invariance (greatest fixed point): Y_0 = S2,
Y_{i+1} = Y_i n pre(Y_i); the controller is set-valued, every input whose
post stays in the fixed point.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from systems.abcd.abstraction import Abstraction
from systems.abcd.boxcount import BoxCounter, dilate
from systems.errors import DimensionError, ParameterError

_log = logging.getLogger(__name__)

ProgressCallback = Callable[[str, int, int], None]

UNREACHED = -1
"""Value of a cell that is not in the winning domain."""


@dataclass(frozen=True)
class SynthesisOptions:
    """Options of the synthesis.

    Attributes
    ----------
    input_cost : ndarray (M,), optional
        Tie-break among the inputs that attain a cell's value: the cheapest
        wins (then the lowest index). None takes the lowest index, as SCOTS
        takes the first input it finds. E.g. |u|^2 for least effort.
    """

    input_cost: np.ndarray | None = None


@dataclass(frozen=True)
class SynthesisResult:
    """Winning domain, value function and inputs, per domain cell of the abstraction.

    Attributes
    ----------
    specification : str
        "reach", "reach_avoid" or "safe".
    winning : ndarray of bool (D,)
    value : ndarray of int32 (D,)
        Worst-case steps to the goal (reach); 0 on winning cells (safe); -1 outside.
    input_index : ndarray of int32 (D,)
        Chosen input per winning cell (-1 elsewhere; -1 on goal cells, which need none).
    allowed : ndarray of bool (D, M) or None
        Safety: every input that keeps the post in the winning domain.
    iterations : int
        Fixed-point iterations.
    seconds : float
    """

    specification: str
    winning: np.ndarray
    value: np.ndarray
    input_index: np.ndarray
    allowed: np.ndarray | None
    iterations: int
    seconds: float

    @property
    def num_winning(self) -> int:
        return int(np.count_nonzero(self.winning))


def _cell_set(mask, abstraction: Abstraction, name: str) -> np.ndarray:
    """A set of cells given on the grid (num grid cells,) or on the domain (D,) -> (D,) bool."""
    mask = np.asarray(mask)
    if mask.dtype != bool:
        raise DimensionError(f"synthesis: {name} must be a bool mask, got dtype {mask.dtype}")
    if mask.shape == (abstraction.grid.num_cells,):
        return mask[abstraction.domain_cells]
    if mask.shape == (abstraction.num_cells,):
        return mask.copy()
    raise DimensionError(f"synthesis: {name} has shape {mask.shape}; give one bool per grid cell "
                         f"({abstraction.grid.num_cells}) or per domain cell "
                         f"({abstraction.num_cells})")


class _Game:
    """What every fixed-point step needs, computed once: source multi-indices, windows, maps."""

    def __init__(self, abstraction: Abstraction):
        self.abstraction = abstraction
        grid = abstraction.grid
        self.grid = grid
        self.M = abstraction.num_inputs
        self.source = grid.flat_to_multi(abstraction.domain_cells).astype(np.int32)
        self.local_of_flat = np.full(grid.num_cells, -1, dtype=np.int64)
        self.local_of_flat[abstraction.domain_cells] = np.arange(abstraction.num_cells)
        self.periodic = np.array(grid.periodic)
        # Posts of x lie in x + [offset_min, offset_max]; a post meets y only if
        # x in y + [-offset_max, -offset_min], i.e. y in x + [offset_min, offset_max].
        self.before = np.maximum(-abstraction.offset_min, 0)
        self.after = np.maximum(abstraction.offset_max, 0)
        self.member = np.zeros(grid.num_cells, dtype=bool)  # the current set Y on the grid

    def set_member(self, local: np.ndarray, value: bool) -> None:
        self.member[self.abstraction.domain_cells[local]] = value

    def near(self, local: np.ndarray) -> np.ndarray:
        """Domain cells whose posts can meet the given cells (a windowed box dilation)."""
        grid = self.grid
        y = self.source[local]
        lo = np.where(self.periodic, 0, np.maximum(y.min(axis=0) - self.after, 0))
        hi = np.where(self.periodic, grid.counts - 1,
                      np.minimum(y.max(axis=0) + self.before, grid.counts - 1))
        counts = hi - lo + 1
        window = np.zeros(tuple(int(c) for c in counts[::-1]), dtype=bool)
        window[tuple((y - lo)[:, j] for j in range(grid.dim - 1, -1, -1))] = True
        # x is near if some y lies in x + [offset_min, offset_max].
        grown = dilate(counts, grid.periodic, window, self.before, self.after)
        hits = np.argwhere(grown)[:, ::-1] + lo
        local_hits = self.local_of_flat[hits @ grid.strides]
        return local_hits[local_hits >= 0]

    def posts_inside(self, local_cells: np.ndarray, usable: np.ndarray) -> np.ndarray:
        """(len(local_cells), M) bool: F2(x2, u) usable and inside the current set Y."""
        a = self.abstraction
        D, M, n = a.num_cells, self.M, self.grid.dim
        use = usable.reshape(D, M)[local_cells]
        if not use.any():
            return use
        x = self.source[local_cells]
        offset = a.post_offset.reshape(D, M, n)[local_cells]
        extent = a.post_extent.reshape(D, M, n)[local_cells]
        window = (x.min(axis=0) + a.offset_min, x.max(axis=0) + a.offset_max)
        counter = BoxCounter(self.grid, ~self.member, self.grid.counts, window=window)
        count = counter.count_posts(x, offset, extent, self.grid.counts, self.grid.periodic)
        return use & (count == 0)


def solve_reach(abstraction: Abstraction, target, avoid=None,
                options: SynthesisOptions | None = None,
                progress: ProgressCallback | None = None) -> SynthesisResult:
    """Reachability (Algorithm 5) or, with ``avoid``, reach-avoid: worst-case value and inputs.

    ``target`` and ``avoid`` are bool masks over the grid's cells or the
    domain's cells; avoid cells are removed from the target.
    """
    start = time.perf_counter()
    D, M = abstraction.num_cells, abstraction.num_inputs
    goal = _cell_set(target, abstraction, "target")
    blocked = np.zeros(D, dtype=bool) if avoid is None else _cell_set(avoid, abstraction, "avoid")
    blocked |= abstraction.avoid_cells
    goal &= ~blocked
    if not goal.any():
        raise ParameterError("solve_reach: the target holds no domain cell (outside the grid or "
                             "the domain, or entirely in the avoid set); enlarge it")
    game = _Game(abstraction)
    cost = _input_cost(options, M)
    usable = abstraction.valid_pairs & ~np.repeat(blocked, M)
    value = np.full(D, UNREACHED, dtype=np.int32)
    choice = np.full(D, -1, dtype=np.int32)
    value[goal] = 0
    won = goal.copy()
    new = np.flatnonzero(goal)
    game.set_member(new, True)
    level = 0
    while new.size:
        candidates = game.near(new)
        candidates = candidates[~won[candidates] & ~blocked[candidates]]
        if candidates.size == 0:
            break
        level += 1
        ok = game.posts_inside(candidates, usable)
        winners = ok.any(axis=1)
        new = candidates[winners]
        value[new] = level
        choice[new] = np.argmin(np.where(ok[winners], cost[None, :], np.inf), axis=1)
        won[new] = True
        game.set_member(new, True)
        if progress is not None:
            progress("reachability", int(won.sum()), D)
    seconds = time.perf_counter() - start
    _log.info("reach: %d of %d cells win, %d levels, %.3f s", won.sum(), D, level, seconds)
    return SynthesisResult("reach" if avoid is None else "reach_avoid", won, value, choice, None,
                           level, seconds)


def _input_cost(options: SynthesisOptions | None, M: int) -> np.ndarray:
    if options is None or options.input_cost is None:
        return np.arange(M, dtype=float)  # lowest index first
    cost = np.asarray(options.input_cost, dtype=float).reshape(-1)
    if cost.shape != (M,) or not np.all(np.isfinite(cost)):
        raise DimensionError(f"SynthesisOptions.input_cost must be {M} finite values, got "
                             f"shape {cost.shape}")
    # The rank of each input in (cost, index) order: ties go to the lowest index.
    order = np.argsort(cost, kind="stable")
    rank = np.empty(M)
    rank[order] = np.arange(M)
    return rank


def solve_safe(abstraction: Abstraction, safe, options: SynthesisOptions | None = None,
               progress: ProgressCallback | None = None) -> SynthesisResult:
    """Safety / invariance: the greatest fixed point Y = Y n pre(Y) inside ``safe``, set-valued."""
    start = time.perf_counter()
    D, M = abstraction.num_cells, abstraction.num_inputs
    keep = _cell_set(safe, abstraction, "safe") & ~abstraction.avoid_cells
    game = _Game(abstraction)
    game.set_member(np.flatnonzero(keep), True)
    usable = abstraction.valid_pairs
    allowed = np.zeros((D, M), dtype=bool)
    candidates = np.flatnonzero(keep)
    iterations = 0
    while candidates.size:
        iterations += 1
        allowed[candidates] = game.posts_inside(candidates, usable)
        removed = candidates[~allowed[candidates].any(axis=1)]
        if removed.size == 0:
            break
        keep[removed] = False
        game.set_member(removed, False)
        candidates = game.near(removed)
        candidates = candidates[keep[candidates]]
        if progress is not None:
            progress("safety", D - int(keep.sum()), D)
    allowed[~keep] = False
    cost = _input_cost(options, M)
    best = np.argmin(np.where(allowed, cost[None, :], np.inf), axis=1)
    choice = np.where(keep, best, -1).astype(np.int32)
    value = np.where(keep, 0, UNREACHED).astype(np.int32)
    seconds = time.perf_counter() - start
    _log.info("safe: %d of %d cells win, %d iterations, %.3f s", keep.sum(), D, iterations,
              seconds)
    return SynthesisResult("safe", keep, value, choice, allowed, iterations, seconds)
