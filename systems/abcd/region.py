"""The abstraction's domain and avoid set as box queries over the domain's window.

"Does the index box B stay in the domain?" and "does B miss the avoid set?"
are answered with summed-area tables (``boxcount``) of the cells outside the
domain and of the avoid cells, built over the domain's window only (see
``cells``): a box reaching outside the window, in a non-periodic dimension,
leaves the domain. Tables are built only when needed: none when the domain
is the whole grid, an avoid table only for the between-samples check.
"""

from __future__ import annotations

import numpy as np

from systems.abcd.boxcount import BoxCounter
from systems.abcd.cells import CellSet
from systems.abcd.grid import UniformGrid
from systems.abcd.posts import box_index_ranges


class DomainRegion:
    """Box queries against a domain (and optionally an avoid set) over the window [lower, upper].

    Parameters
    ----------
    grid : UniformGrid
    domain, avoid : CellSet
    lower, upper : ndarray of int (n,)
        The domain's window (inclusive); periodic dimensions whole.
    avoid_boxes : bool
        Build the avoid table (for the between-samples check).
    """

    def __init__(self, grid: UniformGrid, domain: CellSet, avoid: CellSet, lower, upper,
                 avoid_boxes: bool):
        self.grid = grid
        self.lower = np.asarray(lower, dtype=np.int64)
        self.upper = np.asarray(upper, dtype=np.int64)
        self._periodic = np.array(grid.periodic)
        self._whole = bool(np.all(self.lower == 0) and np.all(self.upper == grid.counts - 1))
        window = (self.lower, self.upper)
        pad = grid.counts
        self.outside = None
        if not domain.is_all:
            inside = domain.window_indicator(self.lower, self.upper)
            if not inside.all():
                self.outside = BoxCounter(grid, ~inside, pad, window=window)
        self.avoid = None
        if avoid_boxes and avoid.count:
            marked = avoid.window_indicator(self.lower, self.upper)
            if marked.any():
                self.avoid = BoxCounter(grid, marked, pad, window=window)

    @property
    def checks_domain(self) -> bool:
        return self.outside is not None or not self._whole

    def leaving(self, lo: np.ndarray, ext: np.ndarray) -> np.ndarray:
        """(P,) bool: the index boxes [lo, lo + ext - 1] (P, n) meet a cell outside the domain."""
        lo = np.asarray(lo, dtype=np.int64)
        ext = np.asarray(ext, dtype=np.int64)
        out = np.zeros(lo.shape[0], dtype=bool)
        if not self._whole:
            free = ~self._periodic
            out |= np.any((lo < self.lower) & free, axis=1)
            out |= np.any((lo + ext - 1 > self.upper) & free, axis=1)
        if self.outside is not None:
            rows = np.flatnonzero(~out)
            if rows.size:
                out[rows] = self.outside.count(self._wrapped(lo[rows]), ext[rows]) > 0
        return out

    def meets_avoid(self, lo: np.ndarray, ext: np.ndarray) -> np.ndarray:
        """(P,) bool: the index boxes (inside the window) meet an avoid cell."""
        if self.avoid is None:
            return np.zeros(np.shape(lo)[0], dtype=bool)
        return self.avoid.count(self._wrapped(np.asarray(lo, dtype=np.int64)), ext) > 0

    def boxes_ok(self, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        """(P,) bool: the float boxes stay in the grid and the domain and miss the avoid set.

        Between samples the sets are closed unions of cells: a box may touch
        a cell outside the domain or an avoid cell on its boundary, not meet
        its interior (``box_index_ranges(..., interior=True)``).
        """
        lo, ext, bad = box_index_ranges(self.grid, lower, upper, interior=True)
        ok = ~bad
        rows = np.flatnonzero(ok)
        if rows.size:
            ok[rows] = ~self.leaving(lo[rows], ext[rows])
        rows = np.flatnonzero(ok)
        if rows.size and self.avoid is not None:
            ok[rows] = ~self.meets_avoid(lo[rows], ext[rows])
        return ok

    def _wrapped(self, lo: np.ndarray) -> np.ndarray:
        if self._periodic.any():
            lo = lo.copy()
            lo[:, self._periodic] %= self.grid.counts[self._periodic]
        return lo
