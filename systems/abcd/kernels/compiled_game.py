"""The reach and safety fixed points with compiled steps (``game_kernel``): the default.

The same level-by-level fixed points as ``numpy_game``: same levels, same
tie-breaks, so both give the same winning set, values, inputs and allowed
inputs (tests/abcd/kernels/test_compiled_game.py). Reach runs by
watch lists of witness cells, safety by candidate steps parallel over the
candidates (``game_kernel``). The memory is estimated and checked first
(``memory.synthesis_bytes``): per pair a witness (a packed box position:
uint32, uint64 for very wide posts), a watch-list link and the usable flag;
per cell a stamp, a watch-list head and candidate slots; per window cell a
byte of Y and the local index.
"""

from __future__ import annotations

import time

import numba
import numpy as np

import systems.abcd.kernels.game_kernel as game_kernel
from systems.abcd.abstraction import Abstraction, AbstractionOptions, compute_abstraction
from systems.abcd.grid import UniformGrid
from systems.abcd.growth_bound import GrowthBound
from systems.abcd.kernels.numba_threads import PARALLEL_LOCK
from systems.abcd.memory import memory_limit, refuse_if_over, synthesis_bytes
from systems.errors import ParameterError

PARALLEL_PAIRS = 1 << 17
"""Safety steps with fewer candidate pairs run on one thread: waking the others costs more (and
on a loaded machine a step waits for its slowest thread)."""


def _safe_step(candidates, game, allowed, keeps) -> None:
    """One ``game_kernel.safe_step``, on every numba thread only if it is big enough."""
    a = game.abstraction
    with PARALLEL_LOCK:
        threads = numba.get_num_threads()
        if candidates.size * game.M < PARALLEL_PAIRS:
            numba.set_num_threads(1)
        try:
            game_kernel.safe_step(candidates, candidates.size, game.M, game.source,
                                  a.post_offset, a.post_extent, allowed, game.member,
                                  game.counts, game.strides, game.periodic, keeps)
        finally:
            numba.set_num_threads(threads)


class CompiledGame:
    """The abstraction in the arrays the compiled steps take, over the domain's window."""

    def __init__(self, abstraction: Abstraction, memory_limit_bytes: int | None, safety: bool):
        a = abstraction
        grid = a.grid
        lower, upper = a.domain_set().window()
        D, M = a.num_cells, a.num_inputs
        refuse_if_over(
            synthesis_bytes(D, M, grid.dim, upper - lower + 1, grid.periodic, chunk_pairs=0,
                            safety=safety, compiled=True),
            memory_limit(memory_limit_bytes), f"synthesis on {D:,} cells x {M} inputs",
            "shrink the domain, coarsen the grid, or raise SynthesisOptions.memory_limit_bytes")
        self.abstraction = a
        self.D, self.M = D, M
        self.counts = (upper - lower + 1).astype(np.int64)
        self.strides = np.concatenate([[1], np.cumprod(self.counts[:-1])]).astype(np.int64)
        self.periodic = np.array(grid.periodic, dtype=bool)
        self.source = grid.flat_to_multi(a.domain_cells) - lower
        window = int(np.prod(self.counts))
        self.local_of_flat = np.full(window, -1, dtype=np.int64 if D >= 2**31 - 1 else np.int32)
        self.local_of_flat[self.source @ self.strides] = np.arange(D)
        self.member = np.zeros(window, dtype=np.uint8)
        self.before = np.maximum(-a.offset_min, 0).astype(np.int64)
        self.after = np.maximum(a.offset_max, 0).astype(np.int64)
        self.stamp = np.zeros(D, dtype=np.int64)
        self.mark = 0
        self.buffer = np.empty(D, dtype=np.int64)

    def set_member(self, cells: np.ndarray, value: int) -> None:
        game_kernel.set_members(np.asarray(cells, dtype=np.int64), self.source, self.strides,
                                self.member, value)

    def near(self, changed: np.ndarray, excluded: np.ndarray) -> np.ndarray:
        """Cells not ``excluded`` whose posts can meet the ``changed`` cells."""
        self.mark += 1
        found = game_kernel.gather(np.asarray(changed, dtype=np.int64), self.source, self.counts,
                                   self.strides, self.periodic, self.before, self.after,
                                   self.local_of_flat, excluded, self.stamp, self.mark,
                                   self.buffer)
        return self.buffer[:found].copy()

    def packing(self):
        """(shifts, masks, dtype) of the packed witness positions (``game_kernel.packing``)."""
        a = self.abstraction
        # Every post lies in x + [offset_min, offset_max]: that bounds its extents.
        widest = np.maximum(a.offset_max - a.offset_min + 1, 1)
        try:
            return game_kernel.packing(widest)
        except ValueError as error:
            raise ParameterError(f"synthesis: {error}; give "
                                 "SynthesisOptions(fixed_point='numpy')") from None


def reach(abstraction: Abstraction, goal, blocked, usable, rank, memory_limit_bytes,
          progress=None):
    """Worst-case reach values: (won, value, choice, levels), as ``synthesis.solve_reach``."""
    game = CompiledGame(abstraction, memory_limit_bytes, safety=False)
    D, M = game.D, game.M
    a = abstraction
    value = np.full(D, -1, dtype=np.int32)
    choice = np.full(D, -1, dtype=np.int32)
    value[goal] = 0
    won = goal.copy()
    excluded = won | blocked
    shifts, masks, dtype = game.packing()
    witness = np.zeros(D * M, dtype=dtype)
    link = np.empty(D * M, dtype=np.int32 if D * M < 2**31 - 1 else np.int64)
    head = np.full(D, -1, dtype=link.dtype)
    best = np.zeros(D, dtype=np.int64)
    touched = np.empty(D, dtype=np.int64)
    game.set_member(np.flatnonzero(goal), 1)
    arrays = (game.source, a.post_offset, a.post_extent)
    grid = (game.counts, game.strides, game.periodic, shifts, masks, game.local_of_flat)
    with PARALLEL_LOCK:
        game_kernel.first_witnesses(M, *arrays, usable, game.member, *grid, excluded, witness,
                                    link)
    found = game_kernel.link_watchers(M, link, head, rank, game.stamp, best, touched)
    level = 1
    while True:
        new = touched[:found].copy()
        value[new] = level
        choice[new] = best[new]
        won[new] = True
        excluded[new] = True
        game.set_member(new, 1)
        if progress is not None:
            progress("reachability", int(np.count_nonzero(won)), D)
        if new.size == 0:
            break
        level += 1
        found = game_kernel.reach_level(new, level, M, *arrays, game.member, *grid, excluded,
                                        rank, witness, link, head, game.stamp, best, touched)
    return won, value, choice, level


def safe(abstraction: Abstraction, keep, usable, memory_limit_bytes, progress=None):
    """Greatest fixed point inside ``keep``: (keep, allowed (D, M), iterations)."""
    game = CompiledGame(abstraction, memory_limit_bytes, safety=True)
    D, M = game.D, game.M
    keep = keep.copy()
    game.set_member(np.flatnonzero(keep), 1)
    allowed = usable.copy()
    keeps = np.empty(D, dtype=np.int64)
    candidates = np.flatnonzero(keep)
    iterations = 0
    while candidates.size:
        iterations += 1
        _safe_step(candidates, game, allowed, keeps)
        removed = candidates[keeps[:candidates.size] == 0]
        if removed.size == 0:
            break
        keep[removed] = False
        game.set_member(removed, 0)
        candidates = game.near(removed, ~keep)
        if progress is not None:
            progress("safety", D - int(keep.sum()), D)
    allowed = allowed.reshape(D, M)
    allowed[~keep] = False
    return keep, allowed, iterations


def prepare() -> float:
    """Load (on first use compile) the compiled games' kernels; seconds spent."""
    start = time.perf_counter()
    grid = UniformGrid(np.zeros(1), np.ones(1), np.array([4]), (False,))
    tiny = compute_abstraction(lambda X, U: U.copy(), grid, np.array([[0.0], [1.0]]),
                               GrowthBound(matrix=lambda u, box: np.zeros((1, 1))),
                               AbstractionOptions(tau=1.0, kernel="numpy"))
    goal = np.array([False, False, False, True])
    usable = tiny.valid_pairs
    reach(tiny, goal, np.zeros(4, dtype=bool), usable, np.arange(2.0), None)
    safe(tiny, ~goal, usable, None)
    return time.perf_counter() - start
