"""The reach and safety fixed points with summed-area tables (``boxcount``), in numpy.

Each step asks "is the post box inside the current set Y?" with a
summed-area table of the complement of Y, built over the domain's window,
for the candidate cells near the cells that just changed (a box dilation,
``boxcount.dilate``). ``compiled_game`` computes the same fixed points with
compiled steps; ``synthesis`` holds the algorithms' statement and picks the
implementation (``SynthesisOptions.fixed_point``).
"""

from __future__ import annotations

import numpy as np

from systems.abcd.abstraction import Abstraction
from systems.abcd.boxcount import BoxCounter, dilate
from systems.abcd.memory import memory_limit, refuse_if_over, synthesis_bytes
from systems.validation import instance_of

UNREACHED = -1


class NumpyGame:
    """What every fixed-point step needs, computed once, over the domain's window.

    ``compact`` is the grid cropped to the window; ``source`` the domain
    cells' multi-indices in it; ``member`` the current set Y on it.
    """

    def __init__(self, abstraction: Abstraction, options, safety: bool):
        instance_of(abstraction, "synthesis: abstraction", Abstraction)
        self.abstraction = abstraction
        grid = abstraction.grid
        lower, upper = abstraction.domain_set().window()
        D, M = abstraction.num_cells, abstraction.num_inputs
        refuse_if_over(
            synthesis_bytes(D, M, grid.dim, upper - lower + 1, grid.periodic,
                            chunk_pairs=options.chunk_pairs, safety=safety),
            memory_limit(options.memory_limit_bytes),
            f"synthesis on {D:,} cells x {M} inputs",
            "shrink the domain, coarsen the grid, or raise SynthesisOptions.memory_limit_bytes")
        compact = grid.crop(lower, upper)
        self.compact = compact
        self.M = M
        self.chunk_cells = max(1, options.chunk_pairs // M)
        self.source = (grid.flat_to_multi(abstraction.domain_cells) - lower).astype(
            compact.multi_index_dtype)
        local_dtype = np.int32 if D < 2**31 - 1 else np.int64
        self.local_of_flat = np.full(compact.num_cells, -1, dtype=local_dtype)
        self.local_of_flat[self.source @ compact.strides] = np.arange(D, dtype=local_dtype)
        self.periodic = np.array(compact.periodic)
        # Posts of x lie in x + [offset_min, offset_max]; a post meets y only if
        # x in y + [-offset_max, -offset_min], i.e. y in x + [offset_min, offset_max].
        self.before = np.maximum(-abstraction.offset_min, 0)
        self.after = np.maximum(abstraction.offset_max, 0)
        self.member = np.zeros(compact.num_cells, dtype=bool)

    def set_member(self, local: np.ndarray, value: bool) -> None:
        self.member[self.source[local] @ self.compact.strides] = value

    def near(self, local: np.ndarray) -> np.ndarray:
        """Domain cells whose posts can meet the given cells (a windowed box dilation)."""
        grid = self.compact
        y = self.source[local].astype(np.int64)
        lo = np.where(self.periodic, 0, np.maximum(y.min(axis=0) - self.after, 0))
        hi = np.where(self.periodic, grid.counts - 1,
                      np.minimum(y.max(axis=0) + self.before, grid.counts - 1))
        counts = hi - lo + 1
        window = np.zeros(tuple(int(c) for c in counts[::-1]), dtype=bool)
        window[tuple((y - lo)[:, j] for j in range(grid.dim - 1, -1, -1))] = True
        # x is near if some y lies in x + [offset_min, offset_max].
        grown = dilate(counts, grid.periodic, window, self.before, self.after)
        slices = tuple(slice(int(lo[j]), int(hi[j]) + 1) for j in range(grid.dim - 1, -1, -1))
        local_hits = self.local_of_flat.reshape(grid.shape)[slices][grown]
        return local_hits[local_hits >= 0].astype(np.int64)

    def posts_inside(self, local_cells: np.ndarray, usable: np.ndarray) -> np.ndarray:
        """(len(local_cells), M) bool: F2(x2, u) usable and inside the current set Y."""
        out = np.zeros((local_cells.size, self.M), dtype=bool)
        for first in range(0, local_cells.size, self.chunk_cells):
            part = slice(first, first + self.chunk_cells)
            out[part] = self._posts_inside(local_cells[part], usable)
        return out

    def _posts_inside(self, local_cells: np.ndarray, usable: np.ndarray) -> np.ndarray:
        a, grid = self.abstraction, self.compact
        D, M, n = a.num_cells, self.M, grid.dim
        use = usable.reshape(D, M)[local_cells]
        if not use.any():
            return use
        x = self.source[local_cells]
        offset = a.post_offset.reshape(D, M, n)[local_cells]
        extent = a.post_extent.reshape(D, M, n)[local_cells]
        lo = np.where(self.periodic, 0, np.maximum(x.min(axis=0) + a.offset_min, 0))
        hi = np.where(self.periodic, grid.counts - 1,
                      np.minimum(x.max(axis=0) + a.offset_max, grid.counts - 1))
        slices = tuple(slice(int(lo[j]), int(hi[j]) + 1) for j in range(n - 1, -1, -1))
        outside_y = ~self.member.reshape(grid.shape)[slices]
        counter = BoxCounter(grid, outside_y, grid.counts, window=(lo, hi))
        count = counter.count_posts(x, offset, extent, grid.counts, grid.periodic)
        return use & (count == 0)

def reach_numpy(game: NumpyGame, goal, blocked, usable, cost, progress):
    """The reach fixed point with summed-area tables: (won, value, choice, levels)."""
    D = goal.size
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
    return won, value, choice, level


def safe_numpy(game: NumpyGame, keep, usable, progress):
    """The safety fixed point with summed-area tables: (keep, allowed (D, M), iterations)."""
    D, M = keep.size, game.M
    keep = keep.copy()
    game.set_member(np.flatnonzero(keep), True)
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
    return keep, allowed, iterations
