"""Sets of grid cells as a user gives them -- every cell, a mask, flat indices -- and their window.

A set is counted and bounded *without* allocating anything proportional to
the grid, so the memory estimate can run first: ``None`` (every cell) costs
nothing, a bool mask over the grid's cells is reduced in place, an index
array is read in chunks. The *window* of a set is the smallest index box
holding it (periodic dimensions are always taken whole); the abstraction's
summed-area tables and the synthesis's working arrays span the window of the
domain, not the whole grid, so a small domain in a huge grid stays cheap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from systems.abcd.grid import UniformGrid
from systems.errors import DimensionError, ParameterError, ParameterTypeError

_CHUNK = 1 << 20


@dataclass(frozen=True, eq=False)
class CellSet:
    """A set of cells of ``grid``: ``mask`` (num_cells,) bool, or sorted ``flat`` indices, or all.

    Build it with :func:`cell_set`; ``count`` is known without allocating.
    """

    grid: UniformGrid
    mask: np.ndarray | None
    flat: np.ndarray | None
    count: int

    @property
    def is_all(self) -> bool:
        return self.mask is None and self.flat is None

    def indices(self) -> np.ndarray:
        """Sorted flat indices, in the grid's ``index_dtype``."""
        dtype = self.grid.index_dtype
        if self.is_all:
            return np.arange(self.grid.num_cells, dtype=dtype)
        if self.mask is not None:
            return np.flatnonzero(self.mask).astype(dtype)
        return self.flat.astype(dtype, copy=False)

    def chunks(self, size: int = _CHUNK):
        """The sorted flat indices in pieces of at most ``size`` (bounded memory)."""
        if self.flat is not None:
            for start in range(0, self.flat.size, size):
                yield self.flat[start:start + size].astype(np.int64)
            return
        for start in range(0, self.grid.num_cells, size):
            stop = min(start + size, self.grid.num_cells)
            if self.mask is None:
                yield np.arange(start, stop, dtype=np.int64)
                continue
            piece = start + np.flatnonzero(self.mask[start:stop])
            if piece.size:  # callers reduce over each piece: never hand them an empty one
                yield piece

    def window(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) multi-index, inclusive, of the smallest box holding the set."""
        grid = self.grid
        full = (np.zeros(grid.dim, dtype=np.int64), grid.counts - 1)
        if self.is_all or self.count == 0:
            return full
        if self.mask is not None:
            shaped = self.mask.reshape(grid.shape)
            lo, hi = np.empty(grid.dim, dtype=np.int64), np.empty(grid.dim, dtype=np.int64)
            for j in range(grid.dim):
                axis = grid.dim - 1 - j
                used = np.flatnonzero(shaped.any(axis=tuple(a for a in range(grid.dim)
                                                            if a != axis)))
                lo[j], hi[j] = used[0], used[-1]
        else:
            lo = np.full(grid.dim, np.iinfo(np.int64).max, dtype=np.int64)
            hi = np.full(grid.dim, -1, dtype=np.int64)
            for start in range(0, self.flat.size, _CHUNK):
                multi = grid.flat_to_multi(self.flat[start:start + _CHUNK])
                lo = np.minimum(lo, multi.min(axis=0))
                hi = np.maximum(hi, multi.max(axis=0))
        periodic = np.array(grid.periodic)
        return np.where(periodic, full[0], lo), np.where(periodic, full[1], hi)

    def member(self, flat: np.ndarray) -> np.ndarray:
        """Whether each of the flat indices ``flat`` is in the set."""
        flat = np.asarray(flat, dtype=np.int64)
        if self.is_all:
            return np.ones(flat.shape, dtype=bool)
        if self.mask is not None:
            return self.mask[flat]
        if self.flat.size == 0:
            return np.zeros(flat.shape, dtype=bool)
        pos = np.minimum(np.searchsorted(self.flat, flat), self.flat.size - 1)
        return self.flat[pos] == flat

    def window_indicator(self, lower, upper) -> np.ndarray:
        """The set on the window ``lower..upper``: a C-ordered bool array of the window's shape."""
        grid = self.grid
        lower = np.asarray(lower, dtype=np.int64)
        upper = np.asarray(upper, dtype=np.int64)
        shape = tuple(int(c) for c in (upper - lower + 1)[::-1])
        if self.is_all:
            return np.ones(shape, dtype=bool)
        if self.mask is not None:
            shaped = self.mask.reshape(grid.shape)
            return shaped[tuple(slice(int(lower[j]), int(upper[j]) + 1)
                                for j in range(grid.dim - 1, -1, -1))].copy()
        out = np.zeros(shape, dtype=bool)
        for start in range(0, self.flat.size, _CHUNK):
            multi = grid.flat_to_multi(self.flat[start:start + _CHUNK]) - lower
            keep = np.all((multi >= 0) & (multi <= upper - lower), axis=1)
            out[tuple(multi[keep, j] for j in range(grid.dim - 1, -1, -1))] = True
        return out


def cell_set(grid: UniformGrid, cells, name: str, default_all: bool) -> CellSet:
    """Validate a set of cells given as None, a bool mask (num_cells,) or integer flat indices.

    ``None`` is every cell if ``default_all``, else the empty set. Indices
    must lie in [0, num_cells); they are sorted and deduplicated.
    """
    if cells is None:
        if default_all:
            return CellSet(grid, None, None, grid.num_cells)
        return CellSet(grid, None, np.zeros(0, dtype=grid.index_dtype), 0)
    array = np.asarray(cells)
    if array.dtype == bool:
        if array.shape != (grid.num_cells,):
            raise DimensionError(f"{name} must be a bool mask of shape ({grid.num_cells},) (one "
                                 f"entry per grid cell) or flat cell indices, got shape "
                                 f"{array.shape}")
        return CellSet(grid, array, None, int(np.count_nonzero(array)))
    if array.dtype.kind not in "iu":
        raise ParameterTypeError(f"{name} must be a bool mask over the grid's cells or integer "
                                 f"flat cell indices, got dtype {array.dtype}")
    flat = array.reshape(-1).astype(np.int64)
    if flat.size and (int(flat.min()) < 0 or int(flat.max()) >= grid.num_cells):
        raise ParameterError(f"{name} holds cell index {int(flat.min())}..{int(flat.max())}, "
                             f"outside 0..{grid.num_cells - 1}")
    if flat.size > 1 and np.any(np.diff(flat) <= 0):
        flat = np.unique(flat)
    return CellSet(grid, None, flat, int(flat.size))
