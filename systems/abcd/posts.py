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

from dataclasses import dataclass

import numpy as np

from systems.abcd.between_samples import hulls_and_displacements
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
    phi = displacement + center
    return _index_range_dimension(grid, j, phi - spread, phi + spread)


def _index_range_dimension(grid: UniformGrid, j: int, left: np.ndarray, right: np.ndarray,
                           interior: bool = False):
    """Cells meeting [left, right] in dimension j (overwrites both): (lo, extent, bad).

    SCOTS's closed recipe by default; with ``interior`` the cells whose
    *interior* meets the interval (an edge exactly on a cell boundary does
    not count), and "bad" only outside the grid's closed extent.
    """
    half = 0.5 * grid.eta[j]
    bad = ~(np.isfinite(left) & np.isfinite(right))
    if not grid.periodic[j]:
        if interior:
            bad |= left < grid.origin[j] - half
            bad |= right > grid.last[j] + half
        else:
            bad |= left <= grid.origin[j] - half
            bad |= right >= grid.last[j] + half
    shift = half - grid.origin[j]
    left += shift
    left /= grid.eta[j]
    right += shift
    right /= grid.eta[j]
    np.floor(left, out=left)
    if interior:
        np.ceil(right, out=right)
        right -= 1.0
        np.maximum(right, left, out=right)
    else:
        np.floor(right, out=right)
    # Far outside the grid the floors need not fit in int64; those rows are bad anyway.
    limit = float(2**62)
    np.clip(np.nan_to_num(left, copy=False, nan=0.0), -limit, limit, out=left)
    np.clip(np.nan_to_num(right, copy=False, nan=0.0), -limit, limit, out=right)
    lo = left.astype(np.int64)
    ext = right.astype(np.int64) - lo + 1
    if grid.periodic[j]:
        np.minimum(ext, grid.counts[j], out=ext)
        np.maximum(ext, 1, out=ext)
    elif interior:
        np.minimum(ext, grid.counts[j] - lo, out=ext)  # an edge on the grid's outer boundary
    lo[bad] = 0
    ext[bad] = 0
    return lo, ext, bad


def box_index_ranges(grid: UniformGrid, lower, upper, interior: bool = False):
    """(lo, extent, bad) multi-index boxes of the cells meeting float boxes (P, n).

    SCOTS's closed recipe, or with ``interior`` the cells whose interior meets
    the box; ``bad`` rows leave the grid (or are not finite); periodic ``lo``
    is not wrapped.
    """
    lower = np.array(lower, dtype=float, copy=True)
    upper = np.array(upper, dtype=float, copy=True)
    lo = np.empty(lower.shape, dtype=np.int64)
    ext = np.empty(lower.shape, dtype=np.int64)
    bad = np.zeros(lower.shape[:-1], dtype=bool)
    for j in range(grid.dim):
        lo[..., j], ext[..., j], bad_j = _index_range_dimension(
            grid, j, lower[..., j], upper[..., j], interior)
        bad |= bad_j
    ext[bad] = 0
    lo[bad] = 0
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
        self.upper = [self.upper[:, :, j].astype(np.int64) for j in range(n)]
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
            k = cell_index[:, j:j + 1].astype(np.int64)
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


@dataclass(frozen=True, eq=False)
class ClassTable:
    """The translation-invariance shortcut: post table, class of each domain cell, and, between
    samples, each class's hull and boxes B_k relative to its point (R, M, n), (R, M, S, n)."""

    posts: InvariantPostTable
    classes: np.ndarray
    hull_lower: np.ndarray | None = None
    hull_upper: np.ndarray | None = None
    piece_lower: np.ndarray | None = None
    piece_upper: np.ndarray | None = None

    def hulls(self, local: np.ndarray, centers: np.ndarray):
        """Between-samples hulls (lower, upper) (C, M, n) of the cells ``local``, or None."""
        if self.hull_lower is None:
            return None
        cls = self.classes[local]
        return (centers[:, None, :] + self.hull_lower[cls],
                centers[:, None, :] + self.hull_upper[cls])

    def pieces_pass(self, local_cells, inputs, centers, box_ok) -> np.ndarray:
        """(P,) bool: every box B_k of the pairs (domain cells, input indices) passes ``box_ok``."""
        cls = self.classes[local_cells]
        ok = np.ones(cls.size, dtype=bool)
        for k in range(self.piece_lower.shape[2]):
            rows = np.flatnonzero(ok)
            if rows.size == 0:
                break
            low = centers[rows] + self.piece_lower[cls[rows], inputs[rows], k]
            high = centers[rows] + self.piece_upper[cls[rows], inputs[rows], k]
            ok[rows] = box_ok(low, high)
        return ok


def invariant_table(f, grid: UniformGrid, domain_cells, inputs, invariant, spread,
                    options, interval=None, z=None) -> ClassTable:
    """The class table of the domain cells; with ``interval`` (M, S, n) also the class boxes."""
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
    del k
    # Invariant coordinates start at 0, so their "displacement" is phi itself: exact sums.
    between = ()
    if interval is None:
        displacement = successor_displacements(f, points, inputs, options.tau, options.substeps,
                                               options.chunk_pairs)
    else:
        low, high, displacement, (piece_low, piece_high) = hulls_and_displacements(
            f, points, inputs, options.tau, options.substeps, interval, z, options.chunk_pairs,
            keep_pieces=True)
        p = points[:, None, :]
        between = (low - p, high - p, piece_low - p[:, :, None, :], piece_high - p[:, :, None, :])
    table = InvariantPostTable(grid, points, index, displacement, spread, invariant)
    return ClassTable(table, classes.astype(np.int64).reshape(-1), *between)


def table_posts(table: ClassTable, grid: UniformGrid, local, k, centers, spread, off, ext,
                f, inputs, options) -> None:
    """Fill a chunk's posts from the class table; ties recomputed by SCOTS's recipe.

    At a tie the per-pair floating-point answer depends on the cell, so those
    pairs are integrated from their own centre, exactly as without the table.
    """
    tie = table.posts.posts_into(table.classes[local], k, off, ext)
    if tie.any():
        cell, j = np.nonzero(tie)
        recompute_pairs(f, grid, inputs, k, centers, cell, j, spread, options.tau,
                        options.substeps, options.chunk_pairs, off, ext)


def recompute_pairs(f, grid: UniformGrid, inputs, k, centers, cell, j, spread, tau: float,
                    substeps: int, batch: int, off, ext) -> None:
    """Posts of the pairs (cell[p], j[p]) of a chunk by the numpy recipe, written into
    ``off``, ``ext`` (C, M, n); at most ``batch`` pairs are integrated at once."""
    cell = np.asarray(cell, dtype=np.int64)
    j = np.asarray(j, dtype=np.int64)
    step = max(1, int(batch))
    for first in range(0, cell.size, step):
        c, u = cell[first:first + step], j[first:first + step]
        x = centers[c]
        displacement = rk4_flow(f, x, inputs[u], tau, substeps) - x
        lo, e = exact_post_boxes(grid, x, displacement[:, None, :], spread[u][:, None, :])
        pair_off = np.zeros((c.size, 1, grid.dim), dtype=np.int16)
        pair_ext = np.zeros((c.size, 1, grid.dim), dtype=np.uint16)
        store_exact(pair_off, pair_ext, lo - k[c][:, None, :], e)
        off[c, u] = pair_off[:, 0]
        ext[c, u] = pair_ext[:, 0]


def store_exact(off_out, ext_out, off, ext) -> None:
    """Check that the posts (C, M, n) fit int16/uint16, write them."""
    live = ext[:, :, 0] > 0
    if live.any():
        low = np.where(live[..., None], off, 0).min(axis=(0, 1))
        high = np.where(live[..., None], off + ext - 1, 0).max(axis=(0, 1))
        if low.min() < np.iinfo(np.int16).min or high.max() > np.iinfo(np.int16).max or \
                ext.max() > np.iinfo(np.uint16).max:
            raise ParameterError("compute_abstraction: a post lies more than 32767 cells from "
                                 "its source; coarsen eta or shorten tau")
    off_out[...] = off
    ext_out[...] = ext
