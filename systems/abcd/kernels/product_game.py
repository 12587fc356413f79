r"""Fixed points on the product of the abstraction with an automaton, with the compiled scans.

Product states are pairs (q, x2) of an automaton state and a domain cell; the
post of (q, x2) under u is {(delta(q, L(x2')), x2') | x2' in F2(x2, u)}
(``specification``). For a source state q, "is that post inside the product set
Y?" is "is the box F2(x2, u) inside Y_q" with

    Y_q = {x2' | (delta(q, L(x2')), x2') in Y},

a set of cells: one byte per window cell per q (``member[q]``), kept up to date as
Y changes (a change of (q', x2') flips x2' in Y_q for every q with
delta(q, L(x2')) = q'). The box scans are ``game_kernel.safe_step`` (stop at the
first post cell outside the set; parallel over the candidate cells), the
candidates those whose posts can meet a changed cell (``game_kernel.gather``),
so each step costs what a step of the plain game costs, once per automaton state.

- ``reach``: least fixed point, level by level (all q against the set of the
  previous level): Y_0 = goal, Y_{i+1} = Y_i u cpre(Y_i); the product states first
  added at level i have worst-case value i; the lowest-ranked winning input is kept.
  Each q runs ``game_kernel``'s watch lists on its set Y_q (a pair scans on from its
  witness only when that cell joins Y_q), so a pair's box is scanned about once.
- ``safe``: greatest fixed point inside a set, every input kept that stays inside.
- ``buchi``: W = nu Z. mu Y. (F n cpre(Z)) u cpre(Y) (F: the accepting product
  states): Z_0 = the safe set; T_k = F n cpre(Z_k); Z_{k+1} = the reach fixed point
  of T_k inside Z_k; until Z_{k+1} = Z_k. On T the input keeps the post in W (an
  accepting visit, then W again), elsewhere the reach input towards T: F is
  visited infinitely often.
"""

from __future__ import annotations

import numba
import numpy as np

import systems.abcd.kernels.game_kernel as game_kernel
from systems.abcd.abstraction import Abstraction
from systems.abcd.kernels.compiled_game import PARALLEL_PAIRS, CompiledGame
from systems.abcd.kernels.numba_threads import PARALLEL_LOCK
from systems.abcd.memory import memory_limit, refuse_if_over


class ProductGame:
    """The abstraction's compiled game, one set per automaton state, and the product's table.

    Parameters
    ----------
    abstraction : Abstraction
    next_state : ndarray of int (Q, D)
        delta(q, L(x2')) for every automaton state q and domain cell x2'.
    blocked : ndarray of bool (Q, D)
        Product states never won (avoided cells, abstraction avoid cells).
    rank : ndarray (M,)
        Tie-break rank of the inputs (lowest wins).
    memory_limit_bytes : int, optional
    """

    def __init__(self, abstraction: Abstraction, next_state, blocked, rank,
                 memory_limit_bytes: int | None = None):
        self.game = CompiledGame(abstraction, memory_limit_bytes, safety=True)
        D, M = self.game.D, self.game.M
        self.Q = int(next_state.shape[0])
        window = self.game.member.size
        # Per automaton state: allowed flags and watch lists (witness + link: 8 bytes) per
        # pair, a set over the window, per cell a dozen int32/int64 vectors; two scratch rows.
        need = self.Q * (9 * D * M + window + 64 * D) + 2 * D * M
        refuse_if_over(need, memory_limit(memory_limit_bytes),
                       f"product game on {self.Q} automaton states x {D:,} cells x {M} inputs",
                       "use a coarser grid or fewer automaton states, or raise "
                       "SynthesisOptions.memory_limit_bytes")
        self.D, self.M = D, M
        self.next = np.asarray(next_state, dtype=np.int64)
        self.blocked = np.asarray(blocked, dtype=bool)
        self.rank = np.asarray(rank, dtype=float)
        self.usable = abstraction.valid_pairs
        self.members = np.zeros((self.Q, window), dtype=np.uint8)
        self.keeps = np.empty(D, dtype=np.int64)
        self.scratch = np.zeros(D * M, dtype=bool)

    # -- the sets Y_q -------------------------------------------------------------------

    def load(self, product_set: np.ndarray) -> None:
        """member[q] = Y_q for the product set (Q, D)."""
        cells = np.arange(self.D)
        self.members[:] = 0
        for q in range(self.Q):
            inside = np.flatnonzero(product_set[self.next[q], cells])
            self._set(q, inside, 1)

    def change(self, q_changed: int, cells: np.ndarray, value: int) -> list[np.ndarray]:
        """(q_changed, cells) joined (1) or left (0) Y: update every Y_q; the cells per q."""
        flipped = []
        for q in range(self.Q):
            sel = cells[self.next[q, cells] == q_changed]
            self._set(q, sel, value)
            flipped.append(sel)
        return flipped

    def _set(self, q: int, cells: np.ndarray, value: int) -> None:
        game_kernel.set_members(np.asarray(cells, dtype=np.int64), self.game.source,
                                self.game.strides, self.members[q], value)

    def near(self, changed: np.ndarray, excluded: np.ndarray) -> np.ndarray:
        return self.game.near(changed, excluded) if changed.size else changed

    # -- one scan -----------------------------------------------------------------------

    def scan(self, q: int, candidates: np.ndarray, allowed: np.ndarray) -> np.ndarray:
        """Refuse, in ``allowed`` (D * M), the candidates' pairs whose post leaves Y_q;
        (c,) bool: an input remains."""
        g = self.game
        a = g.abstraction
        candidates = np.asarray(candidates, dtype=np.int64)
        with PARALLEL_LOCK:
            threads = numba.get_num_threads()
            if candidates.size * self.M < PARALLEL_PAIRS:  # waking the threads costs more
                numba.set_num_threads(1)
            try:
                game_kernel.safe_step(candidates, candidates.size, self.M, g.source,
                                      a.post_offset, a.post_extent, allowed, self.members[q],
                                      g.counts, g.strides, g.periodic, self.keeps)
            finally:
                numba.set_num_threads(threads)
        return self.keeps[:candidates.size] > 0

    def best_inputs(self, q: int, candidates: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(winners, input) among the candidates of q: some usable post inside Y_q."""
        rows = (candidates[:, None] * self.M + np.arange(self.M)).reshape(-1)
        self.scratch[rows] = self.usable[rows]
        ok = self.scan(q, candidates, self.scratch)
        inside = self.scratch[rows].reshape(candidates.size, self.M)[ok]
        best = np.argmin(np.where(inside, self.rank[None, :], np.inf), axis=1)
        self.scratch[rows] = False
        return candidates[ok], best.astype(np.int32)


class _Watches:
    """One automaton state's watch lists (``game_kernel``'s reach scheme on Y_q)."""

    def __init__(self, game: ProductGame, dtype):
        D, M = game.D, game.M
        self.witness = np.zeros(D * M, dtype=dtype)
        self.link = np.empty(D * M, dtype=np.int32 if D * M < 2**31 - 1 else np.int64)
        self.head = np.full(D, -1, dtype=self.link.dtype)
        self.stamp = np.zeros(D, dtype=np.int64)
        self.best = np.zeros(D, dtype=np.int64)
        self.touched = np.empty(D, dtype=np.int64)


def reach(game: ProductGame, goal: np.ndarray, blocked: np.ndarray, progress=None):
    """Least fixed point from ``goal`` (Q, D): (won, value, choice, levels), level by level.

    Each automaton state q keeps the watch lists of ``game_kernel`` on its set Y_q; the
    cells won at level i (all q) join the sets before any q computes level i + 1, so the
    values are the exact worst-case levels.
    """
    Q, D, M = game.Q, game.D, game.M
    g, a = game.game, game.game.abstraction
    won = goal & ~blocked
    value = np.where(won, 0, -1).astype(np.int32)
    choice = np.full((Q, D), -1, dtype=np.int32)
    excluded = won | blocked
    game.load(won)
    shifts, masks, dtype = g.packing()
    arrays = (g.source, a.post_offset, a.post_extent)
    grid = (g.counts, g.strides, g.periodic, shifts, masks, g.local_of_flat)
    watches, found = [], []
    for q in range(Q):
        w = _Watches(game, dtype)
        with PARALLEL_LOCK:
            game_kernel.first_witnesses(M, *arrays, game.usable, game.members[q], *grid,
                                        excluded[q], w.witness, w.link)
        found.append(game_kernel.link_watchers(M, w.link, w.head, game.rank, w.stamp, w.best,
                                               w.touched))
        watches.append(w)
    level = 1
    while any(found):
        flipped = [np.empty(0, dtype=np.int64) for _ in range(Q)]
        for q, w in enumerate(watches):
            cells = w.touched[:found[q]].copy()
            won[q, cells] = True
            excluded[q, cells] = True
            value[q, cells] = level
            choice[q, cells] = w.best[cells]
        for q, w in enumerate(watches):  # the sets change only once every q is done
            for p, cells in enumerate(game.change(q, w.touched[:found[q]].copy(), 1)):
                flipped[p] = np.concatenate([flipped[p], cells])
        if progress is not None:
            progress("product reachability", int(np.count_nonzero(won)), Q * D)
        level += 1
        found = [game_kernel.reach_level(flipped[q], level, M, *arrays, game.members[q], *grid,
                                         excluded[q], game.rank, w.witness, w.link, w.head,
                                         w.stamp, w.best, w.touched)
                 if flipped[q].size else 0 for q, w in enumerate(watches)]
    return won, value, choice, level - 1


def safe(game: ProductGame, keep: np.ndarray, progress=None):
    """Greatest fixed point inside ``keep`` (Q, D): (keep, allowed (Q, D, M), iterations)."""
    Q, D, M = game.Q, game.D, game.M
    keep = keep & ~game.blocked
    allowed = np.repeat(keep, M, axis=1) & game.usable[None, :]
    game.load(keep)
    candidates = [np.flatnonzero(keep[q]) for q in range(Q)]
    iterations = 0
    while any(c.size for c in candidates):
        iterations += 1
        removed = []
        for q in range(Q):
            if candidates[q].size:
                ok = game.scan(q, candidates[q], allowed[q])
                if not ok.all():
                    removed.append((q, candidates[q][~ok]))
        if not removed:
            break
        changed = [np.empty(0, dtype=np.int64) for _ in range(Q)]
        for q, cells in removed:
            keep[q, cells] = False
            for p, flipped in enumerate(game.change(q, cells, 0)):
                changed[p] = np.concatenate([changed[p], flipped])
        candidates = [game.near(changed[q], ~keep[q]) for q in range(Q)]
        if progress is not None:
            progress("product safety", Q * D - int(keep.sum()), Q * D)
    allowed = allowed.reshape(Q, D, M)
    allowed[~keep] = False
    return keep, allowed, iterations


def buchi(game: ProductGame, accepting: np.ndarray, progress=None):
    """Büchi fixed point (module docstring): (won, value, choice, iterations).

    ``accepting`` (Q,) marks the accepting automaton states; value is the
    worst-case number of samples to the next accepting visit (0 on T).
    """
    Q, D = game.Q, game.D
    zone = ~game.blocked
    iterations = 0
    while True:
        iterations += 1
        game.load(zone)
        target = np.zeros((Q, D), dtype=bool)
        target_input = np.full((Q, D), -1, dtype=np.int32)
        for q in np.flatnonzero(accepting):
            cells, best = game.best_inputs(int(q), np.flatnonzero(zone[q]))
            target[q, cells] = True
            target_input[q, cells] = best
        if not target.any():
            empty = np.zeros((Q, D), dtype=bool)
            return empty, np.full((Q, D), -1, np.int32), np.full((Q, D), -1, np.int32), \
                iterations
        won, value, choice, levels = reach(game, target, game.blocked | ~zone, progress)
        iterations += levels
        if np.array_equal(won, zone):
            choice[target] = target_input[target]
            return won, value, choice, iterations
        zone = won
