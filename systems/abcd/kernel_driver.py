r"""The compiled generic kernel of Algorithm 4: successor, post box, per (cell, input), in numba.

This file is a *template*: ``kernel_source`` writes, for each plant, a module
made of the plant's vector field ``rhs(x, u, q)`` (compiled from its
Expressions; ``q`` holds the subexpressions that depend on the input only,
evaluated once per input) followed by the functions below, and numba
compiles that module (``cache=True``: once per plant and machine). The stub
``rhs`` here is only what the functions are written against.

Per (cell c, input u), with h = tau / S, exactly the arithmetic of the numpy
path (``successor.rk4_step``, ``posts.exact_post_boxes``) in the same order:

.. math::

    k_1 = f(x),\ k_2 = f(x + \tfrac{h}{2} k_1),\ k_3 = f(x + \tfrac{h}{2} k_2),\
    k_4 = f(x + h k_3),\quad x \leftarrow x + \tfrac{h}{6}((k_1 + 2 (k_2 + k_3)) + k_4),

    \varphi = (x_S - c) + c,\quad [l, r] = \varphi \mp (r' + z),\quad
    \text{lo} = \lfloor (l - o + \eta/2) / \eta \rfloor,\
    \text{hi} = \lfloor (r - o + \eta/2) / \eta \rfloor,

out of the grid if l <= o - eta/2 or r >= last + eta/2 (o: the first cell's
centre). fastmath stays off (no reassociation, no fused multiply-add), so
each floating-point operation rounds as written. The compiled vector field
may still differ from numpy's in the last bits (numpy's SIMD tan, arctan,
exp, log are not libm's), so a pair whose index arguments lie within
``tie`` cells of an integer, or whose bounds lie that close to the grid's
edge, is flagged and recomputed by the numpy recipe: the kernel's
transitions are those of the numpy path, pair for pair.
"""

import numpy as np
from numba import njit, prange

# -- generated: begin --------------------------------------------------------------------


@njit(cache=True)
def rhs(x, u, q):  # pragma: no cover - replaced by the plant's vector field
    return (u[0] + q[0] + x[0],)


# -- generated: end ----------------------------------------------------------------------

INT16_MIN, INT16_MAX, UINT16_MAX = -32768, 32767, 65535
INDEX_LIMIT = float(2**62)


@njit(cache=True)
def flow(x, u, q, h, substeps, k1, k2, k3, stage):
    """x <- x(tau) by ``substeps`` classical RK4 steps of length h (in place)."""
    n = x.size
    for _ in range(substeps):
        a = rhs(x, u, q)
        for i in range(n):
            k1[i] = a[i]
            stage[i] = x[i] + (0.5 * h) * k1[i]
        b = rhs(stage, u, q)
        for i in range(n):
            k2[i] = b[i]
            stage[i] = x[i] + (0.5 * h) * k2[i]
        c = rhs(stage, u, q)
        for i in range(n):
            k3[i] = c[i]
            stage[i] = x[i] + h * k3[i]
        d = rhs(stage, u, q)
        for i in range(n):
            x[i] = x[i] + (h / 6.0) * ((k1[i] + (k2[i] + k3[i]) * 2.0) + d[i])


@njit(cache=True)
def _near_integer(value, tie):
    frac = value - np.floor(value)
    return frac < tie or 1.0 - frac < tie


@njit(cache=True)
def _clipped_floor(value):
    return min(max(np.floor(value), -INDEX_LIMIT), INDEX_LIMIT)


@njit(cache=True)
def post_of_pair(x, center, multi_row, spread_row, origin, eta, last, counts, periodic, tie,
                 lo_out, ext_out):
    """Post box of one successor x: 0 = box, 1 = empty (leaves the grid), 2 = tie, 3 = too far.

    ``lo_out`` receives the lower corner minus the source cell, ``ext_out`` the extents.
    """
    n = x.size
    status = 0
    for i in range(n):
        d = x[i] - center[i]
        phi = d + center[i]
        left = phi - spread_row[i]
        right = phi + spread_row[i]
        if not (np.isfinite(left) and np.isfinite(right)):
            return 1
        half = 0.5 * eta[i]
        if not periodic[i]:
            low_edge = origin[i] - half
            high_edge = last[i] + half
            if abs(left - low_edge) <= tie * eta[i] or abs(right - high_edge) <= tie * eta[i]:
                status = 2
            elif left <= low_edge or right >= high_edge:
                return 1
        shift = half - origin[i]
        a = (left + shift) / eta[i]
        b = (right + shift) / eta[i]
        if _near_integer(a, tie) or _near_integer(b, tie):
            status = 2
        lo = np.int64(_clipped_floor(a))
        ext = np.int64(_clipped_floor(b)) - lo + 1
        if periodic[i]:
            ext = max(min(ext, counts[i]), 1)
        lo_out[i] = lo - multi_row[i]
        ext_out[i] = ext
    if status == 0:
        for i in range(n):
            if lo_out[i] < INT16_MIN or lo_out[i] + ext_out[i] - 1 > INT16_MAX \
                    or ext_out[i] > UINT16_MAX:
                return 3
    return status


@njit(parallel=True, cache=True)
def posts(multi, skip, inputs, q, spread, origin, eta, last, counts, periodic, h, substeps,
          tie, offset, extent, flags):
    """Post boxes of cells ``multi`` (C, n) under every input (M, m), parallel over cells.

    Writes rows c * M + j of ``offset`` (int16) and ``extent`` (uint16), zero for
    F2 = empty and for ``skip`` cells (the avoid set); ``flags`` (C * M) receives
    2 at ties (rows left zero, to be recomputed) and 3 where a post lies more than
    32767 cells from its source.
    """
    C, n = multi.shape
    M = inputs.shape[0]
    for c in prange(C):
        center = np.empty(n)
        x = np.empty(n)
        k1 = np.empty(n)
        k2 = np.empty(n)
        k3 = np.empty(n)
        stage = np.empty(n)
        lo = np.empty(n, dtype=np.int64)
        ext = np.empty(n, dtype=np.int64)
        for i in range(n):
            center[i] = origin[i] + multi[c, i] * eta[i]
        for j in range(M):
            row = c * M + j
            flags[row] = 0
            for i in range(n):
                offset[row, i] = 0
                extent[row, i] = 0
            if skip[c]:
                continue
            for i in range(n):
                x[i] = center[i]
            flow(x, inputs[j], q[j], h, substeps, k1, k2, k3, stage)
            status = post_of_pair(x, center, multi[c], spread[j], origin, eta, last, counts,
                                  periodic, tie, lo, ext)
            if status == 0:
                for i in range(n):
                    offset[row, i] = lo[i]
                    extent[row, i] = ext[i]
            elif status >= 2:
                flags[row] = status


@njit(parallel=True, cache=True)
def successors(points, which, inputs, q, h, substeps, out):
    """x(tau) from each point (P, n) under input ``which[p]``: the kernel's own flow (tests)."""
    P, n = points.shape
    for p in prange(P):
        x = points[p].copy()
        k1 = np.empty(n)
        k2 = np.empty(n)
        k3 = np.empty(n)
        stage = np.empty(n)
        flow(x, inputs[which[p]], q[which[p]], h, substeps, k1, k2, k3, stage)
        out[p] = x
