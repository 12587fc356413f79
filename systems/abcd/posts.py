"""Post boxes of Algorithm 4 (lines 3-9): the cells meeting phi(tau, c, u) +- (r' + z).

Two ways, with the same answer:

- ``exact_post_boxes``: SCOTS's floating-point recipe (``Abstraction::compute_gb``)
  for every (cell, input) pair: left = phi - r' - z, right = phi + r' + z;
  out of the domain if left <= first - eta/2 or right >= last + eta/2; index
  range floor((left - first + eta/2) / eta) .. floor((right - first + eta/2) / eta).
- ``InvariantPostTable``: when f does not depend on the dimensions J, for
  j in J the index argument is k_j + A_j with A_j = (d_j - s_j + eta_j/2) / eta_j
  depending only on the cell's class and the input, so floor(k_j + A_j) =
  k_j + floor(A_j) and "out of the domain" is k_j + floor(A_j) < 0 or
  k_j + floor(B_j) > count_j - 1. One table per (class, input) then serves
  every cell. Where A_j or B_j lies within rounding of an integer (a tie,
  where the per-pair floating-point result depends on k_j), those pairs are
  recomputed with the exact recipe, so both ways agree pair by pair.
"""

from __future__ import annotations

import numpy as np

from systems.abcd.grid import UniformGrid
from systems.abcd.successor import rk4_flow, successor_displacements
from systems.errors import ParameterError

TIE_ULPS = 64.0
"""A table entry within TIE_ULPS * eps * (count + |A| + 1) of an integer is a tie."""


def exact_post_boxes(grid: UniformGrid, centers, displacement, spread):
    """(lower multi-index, extent) of the posts, int64 arrays shaped like ``displacement``.

    ``centers`` (C, n), ``displacement`` (C, M, n), ``spread`` = r' + z (M, n) or (C, M, n).
    Extent rows are 0 where F2 is empty (the post leaves the grid, or phi is not finite).
    """
    C, M, n = displacement.shape
    lo = np.empty((C, M, n), dtype=np.int64)
    ext = np.empty((C, M, n), dtype=np.int64)
    bad = np.zeros((C, M), dtype=bool)
    for j in range(n):
        lo[:, :, j], ext[:, :, j], bad_j = _exact_dimension(
            grid, j, centers[:, j:j + 1], displacement[:, :, j], spread[..., j])
        bad |= bad_j
    ext[bad] = 0
    lo[bad] = 0
    return lo, ext


def _exact_dimension(grid: UniformGrid, j: int, center, displacement, spread):
    """SCOTS's recipe in dimension j: (lo, extent, out of the domain or not finite)."""
    half = 0.5 * grid.eta[j]
    phi = displacement + center
    left = phi - spread
    right = phi + spread
    bad = ~np.isfinite(phi)
    if not grid.periodic[j]:
        bad |= left <= grid.origin[j] - half
        bad |= right >= grid.last[j] + half
    shift = half - grid.origin[j]
    left += shift
    left /= grid.eta[j]
    right += shift
    right /= grid.eta[j]
    np.floor(left, out=left)
    np.floor(right, out=right)
    np.nan_to_num(left, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
    np.nan_to_num(right, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
    lo = left.astype(np.int64)
    ext = right.astype(np.int64) - lo + 1
    if grid.periodic[j]:
        np.minimum(ext, grid.counts[j], out=ext)
    return lo, ext, bad


class InvariantPostTable:
    """Post boxes per (class, input) for a plant whose f ignores the dimensions ``invariant``.

    Parameters
    ----------
    grid : UniformGrid
    class_points : ndarray (R, n)
        One point per class: the free coordinates of its cells, 0 in ``invariant``.
    class_index : ndarray (R, n) of int
        Multi-index of the class's cells in the free dimensions (any value in ``invariant``).
    displacement : ndarray (R, M, n)
        phi(tau, p, u) - p at the class points.
    spread : ndarray (M, n)
        r' + z.
    invariant : tuple of int
    """

    def __init__(self, grid: UniformGrid, class_points, class_index, displacement, spread,
                 invariant: tuple[int, ...]):
        R, M, n = displacement.shape
        self.grid = grid
        self.invariant = tuple(invariant)
        class_index = np.asarray(class_index, dtype=np.int64)
        self.offset = np.zeros((R, M, n), dtype=np.int64)
        self.extent = np.zeros((R, M, n), dtype=np.int64)
        self.upper = np.zeros((R, M, n), dtype=np.int64)  # floor(B) in invariant dimensions
        self.bad = np.zeros((R, M), dtype=bool)
        self.tie = np.zeros((R, M), dtype=bool)
        half = 0.5 * grid.eta
        eps = np.finfo(float).eps
        for j in range(n):
            if j not in self.invariant:
                # The class fixes the free coordinates: the exact recipe once per class.
                lo, ext, bad = _exact_dimension(grid, j, class_points[:, j:j + 1],
                                                displacement[:, :, j], spread[None, :, j])
                self.offset[:, :, j] = lo - class_index[:, j:j + 1]
                self.extent[:, :, j] = ext
                self.bad |= bad
                continue
            a = (displacement[:, :, j] - spread[None, :, j] + half[j]) / grid.eta[j]
            b = (displacement[:, :, j] + spread[None, :, j] + half[j]) / grid.eta[j]
            finite = np.isfinite(a) & np.isfinite(b)
            a = np.where(finite, a, 0.0)
            b = np.where(finite, b, 0.0)
            self.bad |= ~finite
            tolerance = TIE_ULPS * eps * (grid.counts[j] + np.abs(a) + np.abs(b) + 1.0)
            self.tie |= np.abs(a - np.round(a)) < tolerance
            self.tie |= np.abs(b - np.round(b)) < tolerance
            self.offset[:, :, j] = np.floor(a)
            self.upper[:, :, j] = np.floor(b)
            ext = self.upper[:, :, j] - self.offset[:, :, j] + 1
            if grid.periodic[j]:
                np.minimum(ext, grid.counts[j], out=ext)
            self.extent[:, :, j] = ext
        self.tie &= ~self.bad
        self.extent[self.bad] = 0
        self.offset[self.bad] = 0
        _check_small(self.offset, self.extent)
        self.offset = self.offset.astype(np.int16)
        self.extent = self.extent.astype(np.uint16)
        self.upper = [self.upper[:, :, j].astype(np.int32) for j in range(n)]
        live = self.extent[:, :, 0] > 0
        hi = self.offset.astype(np.int64) + self.extent - 1
        self.offset_min = np.min(np.where(live[..., None], self.offset, 0), axis=(0, 1))
        self.offset_max = np.max(np.where(live[..., None], hi, 0), axis=(0, 1))

    def posts_into(self, classes: np.ndarray, cell_index: np.ndarray, offset_out: np.ndarray,
                   extent_out: np.ndarray) -> np.ndarray:
        """Write the posts of cells (classes (C,), multi-indices (C, n)) into (C, M, n) outputs.

        Extent rows are 0 where F2 is empty. Returns ``tie`` (C, M): pairs to recompute exactly.
        """
        np.take(self.offset, classes, axis=0, out=offset_out)
        np.take(self.extent, classes, axis=0, out=extent_out)
        bad = None
        for j in self.invariant:
            if self.grid.periodic[j]:
                continue
            k = cell_index[:, j:j + 1].astype(np.int32)
            out_low = offset_out[:, :, j] < -k
            out_high = np.take(self.upper[j], classes, axis=0) > self.grid.counts[j] - 1 - k
            step = out_low | out_high
            bad = step if bad is None else bad | step
        if bad is not None and bad.any():
            extent_out[bad] = 0
            offset_out[bad] = 0
        return np.take(self.tie, classes, axis=0)


def _check_small(offset, extent) -> None:
    if offset.size and (offset.min() < np.iinfo(np.int16).min
                        or (offset + extent).max() > np.iinfo(np.int16).max
                        or extent.max() > np.iinfo(np.uint16).max):
        raise ParameterError("compute_abstraction: a post lies more than 32767 cells from its "
                             "source; coarsen eta or shorten tau")


def invariant_table(f, grid: UniformGrid, domain_cells, inputs, invariant, spread,
                    options) -> tuple:
    """(InvariantPostTable, class displacements (R, M, n), class of each domain cell (D,))."""
    free = np.array([j for j in range(grid.dim) if j not in invariant], dtype=np.int64)
    k = grid.flat_to_multi(domain_cells)
    if free.size == 0:
        key = np.zeros(domain_cells.size, dtype=np.int64)
    else:
        key = k[:, free] @ np.concatenate([[1], np.cumprod(grid.counts[free][:-1])])
    _, first, classes = np.unique(key, return_index=True, return_inverse=True)
    points = np.zeros((first.size, grid.dim))
    index = np.zeros((first.size, grid.dim), dtype=np.int64)
    if free.size:
        index[:, free] = k[first][:, free]
        points[:, free] = grid.origin[free] + index[:, free] * grid.eta[free]
    # Invariant coordinates start at 0, so their "displacement" is phi itself: exact sums.
    displacement = successor_displacements(f, points, inputs, options.tau, options.substeps,
                                           options.chunk_pairs)
    table = InvariantPostTable(grid, points, index, displacement, spread, invariant)
    return table, displacement, classes.astype(np.int64).reshape(-1)


def table_posts(table, grid: UniformGrid, local, k, centers, spread, off, ext, stats,
                f, inputs, options) -> None:
    """Fill a chunk's posts from the class table; ties recomputed by SCOTS's recipe.

    At a tie the per-pair floating-point answer depends on the cell, so those
    pairs are integrated from their own centre, exactly as without the table.
    """
    post_table, _, classes = table
    cls = classes[local]
    tie = post_table.posts_into(cls, k, off, ext)
    stats.offset_min = np.minimum(stats.offset_min, post_table.offset_min)
    stats.offset_max = np.maximum(stats.offset_max, post_table.offset_max)
    if tie.any():
        cell, j = np.nonzero(tie)
        x = centers[cell]
        displacement = rk4_flow(f, x, inputs[j], options.tau, options.substeps) - x
        lo, e = exact_post_boxes(grid, x, displacement[:, None, :], spread[j][:, None, :])
        tie_off = np.zeros((cell.size, 1, grid.dim), dtype=np.int16)
        tie_ext = np.zeros((cell.size, 1, grid.dim), dtype=np.uint16)
        store_exact(tie_off, tie_ext, lo - k[cell][:, None, :], e, stats)
        off[cell, j] = tie_off[:, 0]
        ext[cell, j] = tie_ext[:, 0]


def store_exact(off_out, ext_out, off, ext, stats) -> None:
    """Check that a chunk fits int16/uint16, update the offset bounds, write it."""
    live = ext[:, :, 0] > 0
    if live.any():
        low = np.where(live[..., None], off, 0).min(axis=(0, 1))
        high = np.where(live[..., None], off + ext - 1, 0).max(axis=(0, 1))
        if low.min() < np.iinfo(np.int16).min or high.max() > np.iinfo(np.int16).max or \
                ext.max() > np.iinfo(np.uint16).max:
            raise ParameterError("compute_abstraction: a post lies more than 32767 cells from "
                                 "its source; coarsen eta or shorten tau")
        stats.offset_min = np.minimum(stats.offset_min, low)
        stats.offset_max = np.maximum(stats.offset_max, high)
    off_out[...] = off
    ext_out[...] = ext
