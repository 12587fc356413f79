"""Counting set cells inside index boxes: an n-D summed-area table, and box dilation.

The transition relation stores each post F2(x, u) as an index box, so the
questions the synthesis asks -- "is the post inside the winning set?", "is
it inside the domain?" -- become "does the box hold zero cells of the
complement?". With the inclusive prefix sum S of the complement's indicator,
the count in the box [lo, lo + e - 1] is the inclusion-exclusion sum over the
2^n corners (Crow 1984, summed-area tables):

    count = sum_{s in {0,1}^n} (-1)^(n - |s|) S[lo - 1 + s * e],

O(2^n) per box whatever its size. Periodic dimensions are handled by padding
the indicator with wrapped copies. Arrays follow ``UniformGrid.shape``
(C order, dimension 0 last/fastest).

Dtypes: the table holds counts, so int32 suffices while it has fewer than
2^31 entries (int64 beyond); every table *index* is computed in int64, and
post extents (stored as uint16) and offsets (int16) are widened to int64
before they are multiplied by a stride -- NumPy keeps ``uint16 * int`` in
uint16 and wraps silently, which once made 4-D posts look inside the winning
set. Each query checks that its corner indices lie in the table.
"""

from __future__ import annotations

import itertools

import numpy as np

from systems.abcd.grid import UniformGrid


class BoxCounter:
    """Summed-area table of a boolean indicator over a grid's cells, or over a window of them.

    Parameters
    ----------
    grid : UniformGrid
    indicator : ndarray of bool
        The cells to count: shape (num_cells,) or ``grid.shape`` (the whole
        grid), or, with ``window``, the window's own C-ordered shape.
    periodic_pad : ndarray of int (n,), optional
        For each periodic dimension, the largest box extent to be queried
        (boxes may wrap around); ignored for non-periodic dimensions.
    window : (lower, upper) multi-indices, optional
        Build the table over these cells only (inclusive); every queried box
        must lie inside. Periodic dimensions are always taken whole.
    """

    def __init__(self, grid: UniformGrid, indicator: np.ndarray, periodic_pad=None,
                 window=None):
        n = grid.dim
        periodic = np.array(grid.periodic)
        pad = np.zeros(n, dtype=np.int64)
        if periodic_pad is not None:
            pad = np.where(periodic, np.asarray(periodic_pad, dtype=np.int64), 0)
        pad = np.minimum(pad, grid.counts)
        a = np.asarray(indicator, dtype=bool)
        w_lo = np.zeros(n, dtype=np.int64)
        if window is not None:
            w_lo = np.where(periodic, 0, np.maximum(np.asarray(window[0], dtype=np.int64), 0))
            w_hi = np.where(periodic, grid.counts - 1,
                            np.minimum(np.asarray(window[1], dtype=np.int64), grid.counts - 1))
            window_shape = tuple(int(c) for c in (w_hi - w_lo + 1)[::-1])
            if a.size == int(np.prod(window_shape, dtype=np.int64)):
                a = a.reshape(window_shape)
            else:
                a = a.reshape(grid.shape)[tuple(slice(int(w_lo[j]), int(w_hi[j]) + 1)
                                                for j in range(n - 1, -1, -1))]
        else:
            a = a.reshape(grid.shape)
        if np.any(pad > 0):
            a = np.pad(a, [(int(p), int(p)) for p in pad[::-1]], mode="wrap")
        table_shape = tuple(s + 1 for s in a.shape)
        table = np.zeros(table_shape, dtype=table_dtype(int(np.prod(table_shape, dtype=float))))
        table[(slice(1, None),) * n] = a
        for axis in range(n):
            np.cumsum(table, axis=axis, out=table)
        self._table = table.reshape(-1)
        padded_counts = np.array(table.shape[::-1], dtype=np.int64)  # dimension 0 first
        self._strides = np.concatenate([[1], np.cumprod(padded_counts[:-1])]).astype(np.int64)
        self._shift = pad - w_lo
        self._corners = np.array(list(itertools.product((0, 1), repeat=n)), dtype=np.int64)
        self._signs = np.where((n - self._corners.sum(axis=1)) % 2 == 0, 1, -1)

    def count(self, lower, extent) -> np.ndarray:
        """Indicator cells in the boxes [lower, lower + extent - 1] (rows of (P, n) int arrays).

        ``lower`` is a multi-index (in periodic dimensions wrapped into
        [0, count)); ``extent`` >= 1.
        """
        lo = np.asarray(lower)
        e = np.asarray(extent)
        n = lo.shape[1]
        base = np.zeros(lo.shape[0], dtype=np.int64)
        steps = []
        for j in range(n):
            corner = np.add(lo[:, j], int(self._shift[j]), dtype=np.int64)
            corner *= int(self._strides[j])
            base += corner
            steps.append(np.multiply(e[:, j], int(self._strides[j]), dtype=np.int64))
        return self._sum_corners(base, steps)

    def count_posts(self, source, offset, extent, counts, periodic) -> np.ndarray:
        """Counts in the boxes [source + offset, + extent - 1] for sources (C, n), (C, M, n) boxes.

        The per-(cell, input) form of ``count`` without building (C, M, n)
        corner arrays: the flat table index is accumulated dimension by
        dimension on (C, M) arrays. Periodic dimensions are wrapped here.
        """
        C, M, n = offset.shape
        # The source's share of the lower corner is one number per cell (C, 1); a periodic
        # dimension wraps the whole corner, so it is summed per pair.
        strides = self._strides.astype(np.int64)
        free = ~np.asarray(periodic, dtype=bool)
        source = np.asarray(source, dtype=np.int64)
        base = np.empty((C, M), dtype=np.int64)
        base[...] = ((source[:, free] + self._shift[free]) @ strides[free])[:, None]
        lower = np.empty((C, M), dtype=np.int64)
        steps = []
        for j in range(n):
            if free[j]:
                np.multiply(offset[:, :, j], int(strides[j]), out=lower, dtype=np.int64)
            else:
                np.add(offset[:, :, j], source[:, j:j + 1], out=lower, dtype=np.int64)
                lower %= int(counts[j])
                lower += int(self._shift[j])
                lower *= int(strides[j])
            base += lower
            steps.append(np.multiply(extent[:, :, j], int(strides[j]), dtype=np.int64))
        return self._sum_corners(base, steps)

    def _sum_corners(self, base: np.ndarray, steps: list) -> np.ndarray:
        """Inclusion-exclusion over the 2^n box corners of the prefix-sum table.

        ``base`` holds the flat table index of each box's lower corner, ``steps[j]``
        the index offset of its extent along dimension j (arrays of base's shape).
        Every corner index is at least ``base``: a negative one (which numpy would
        wrap silently) is refused here, one past the table by ``np.take``.
        """
        table = self._table
        if base.size and int(base.min()) < 0:
            raise IndexError(f"BoxCounter: a queried box starts at table index {int(base.min())} "
                             "< 0 (a box outside the window the table was built for)")
        index = np.empty(base.shape, dtype=np.int64)
        gathered = np.empty(base.shape, dtype=table.dtype)
        total = np.zeros(base.shape, dtype=np.int64)
        for corner, sign in zip(self._corners, self._signs, strict=True):
            bits = np.flatnonzero(corner)
            if bits.size:
                np.add(base, steps[bits[0]], out=index)
                for j in bits[1:]:
                    index += steps[j]
            try:
                np.take(table, index if bits.size else base, out=gathered)
            except IndexError:
                raise IndexError(f"BoxCounter: a queried box reaches past the table's "
                                 f"{table.size} entries (a box outside the window the table was "
                                 "built for)") from None
            if sign > 0:
                total += gathered
            else:
                total -= gathered
        return total


def table_dtype(entries: float) -> type:
    """Dtype of a summed-area table with ``entries`` cells: int32 below 2^31, else int64."""
    return np.int32 if entries < 2**31 else np.int64


def table_bytes(window_counts, periodic, pad) -> int:
    """Bytes ``BoxCounter`` allocates over a window: the table and the padded indicator copy."""
    counts = np.asarray(window_counts, dtype=float)
    padded = counts + np.where(np.asarray(periodic, dtype=bool),
                               2 * np.minimum(np.asarray(pad, dtype=float), counts), 0.0)
    entries = float(np.prod(padded + 1.0))
    return int(entries * (np.dtype(table_dtype(entries)).itemsize + 1))


def dilate(shape_counts, periodic, mask: np.ndarray, before, after) -> np.ndarray:
    """Cells x with some set cell in x + [-before, after] (per dimension): a box dilation.

    ``mask`` is a C-ordered array of shape ``shape_counts[::-1]`` (dimension 0
    last, as ``UniformGrid.shape``). Separable: along each axis, OR of shifted
    copies by doubling shifts (log of the radius passes), wrapping in periodic
    dimensions.
    """
    counts = np.asarray(shape_counts, dtype=np.int64)
    n = counts.size
    a = np.asarray(mask, dtype=bool).reshape(tuple(int(c) for c in counts[::-1]))
    for j in range(n):
        axis = n - 1 - j
        a = _grow_axis(a, axis, int(after[j]), bool(periodic[j]))   # y = x + s, s in 0..after
        a = _grow_axis(a, axis, -int(before[j]), bool(periodic[j]))  # y = x - s
    return a


def _grow_axis(a: np.ndarray, axis: int, reach: int, periodic: bool) -> np.ndarray:
    """out[x] = OR of a[x + s] for s between 0 and ``reach`` (either sign), by doubling."""
    total = abs(reach)
    count = a.shape[axis]
    if total == 0 or count == 0:
        return a
    sign = 1 if reach > 0 else -1
    out = a.copy()
    covered = 1  # out[x] = OR over s in [0, covered) of a[x + sign s]
    while covered <= total:
        step = min(covered, total + 1 - covered)
        out = out | _shifted(out, axis, sign * step, periodic)
        covered += step
    return out


def _shifted(a: np.ndarray, axis: int, shift: int, periodic: bool) -> np.ndarray:
    """b[x] = a[x + shift] (False past the ends unless periodic)."""
    if periodic:
        return np.roll(a, -shift, axis=axis)
    count = a.shape[axis]
    b = np.zeros_like(a)
    if abs(shift) >= count:
        return b
    src = [slice(None)] * a.ndim
    dst = [slice(None)] * a.ndim
    if shift > 0:
        src[axis], dst[axis] = slice(shift, None), slice(0, count - shift)
    else:
        src[axis], dst[axis] = slice(0, count + shift), slice(-shift, None)
    b[tuple(dst)] = a[tuple(src)]
    return b
