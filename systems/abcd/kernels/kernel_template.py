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
``tie`` cells plus 64 ulps of their size of an integer, or whose bounds lie
that close to the grid's edge, is flagged and recomputed by the numpy
recipe: the kernel's transitions are those of the numpy path, pair for pair.
"""

import numpy as np
from numba import njit, prange

# -- generated: begin --------------------------------------------------------------------


@njit(cache=True, inline="always")
def rhs(x, u, q):  # pragma: no cover - replaced by the plant's vector field
    return (u[0] + q[0] + x[0],)


# -- generated: end ----------------------------------------------------------------------

INT16_MIN, INT16_MAX, UINT16_MAX = -32768, 32767, 65535
INDEX_LIMIT = float(2**62)
TIE, TOO_FAR = 2, 3
ULPS = 64.0 * 2.220446049250313e-16


@njit(cache=True)
def _tolerance(value, tie):
    """The tie band around an index argument: ``tie`` cells, and 64 ulps of its size."""
    return tie + ULPS * (abs(value) + 1.0)


@njit(cache=True)
def _near_integer(value, tie):
    frac = value - np.floor(value)
    band = _tolerance(value, tie)
    return frac < band or 1.0 - frac < band


@njit(cache=True)
def _clipped_floor(value):
    return min(max(np.floor(value), -INDEX_LIMIT), INDEX_LIMIT)


@njit(cache=True, inline="always")
def _rk4_flow(x, u, qj, h, substeps, k1, k2, k3, stage):
    """x <- x(tau) in place: ``substeps`` classical RK4 steps of h, as successor.rk4_step.

    Inlined into its callers by numba (``inline="always"``, at the IR level), so
    the per-pair loop of ``posts`` pays no call and the test entry ``successors``
    runs the very same arithmetic.
    """
    n = x.size
    for _ in range(substeps):
        a = rhs(x, u, qj)
        for i in range(n):
            k1[i] = a[i]
            stage[i] = x[i] + (0.5 * h) * k1[i]
        b = rhs(stage, u, qj)
        for i in range(n):
            k2[i] = b[i]
            stage[i] = x[i] + (0.5 * h) * k2[i]
        d3 = rhs(stage, u, qj)
        for i in range(n):
            k3[i] = d3[i]
            stage[i] = x[i] + h * k3[i]
        d4 = rhs(stage, u, qj)
        for i in range(n):
            x[i] = x[i] + (h / 6.0) * ((k1[i] + (k2[i] + k3[i]) * 2.0) + d4[i])


# The rest of the per-pair loop is written out in full, not as helper calls: numba counts
# the references of every array passed to a (non-inlined) call, which cost more than the
# RK4 step itself.


@njit(parallel=True, cache=True)
def posts(multi, skip, inputs, q, spread, origin, eta, last, counts, periodic, h, substeps,
          tie, offset, extent, flags):
    """Post boxes of cells ``multi`` (C, n) under every input (M, m), parallel over cells.

    Writes rows c * M + j of ``offset`` (int16) and ``extent`` (uint16), zero for
    F2 = empty and for ``skip`` cells (the avoid set); ``flags`` (C * M) receives
    TIE (rows left zero, to be recomputed) and TOO_FAR where a post lies more than
    32767 cells from its source.
    """
    C, n = multi.shape
    M, m, K = inputs.shape[0], inputs.shape[1], q.shape[1]
    for c in prange(C):
        u = np.empty(m)  # the input and its terms, copied: a view per pair costs more
        qj = np.empty(K)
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
            for i in range(m):
                u[i] = inputs[j, i]
            for i in range(K):
                qj[i] = q[j, i]
            for i in range(n):
                x[i] = center[i]
            _rk4_flow(x, u, qj, h, substeps, k1, k2, k3, stage)
            status = 0  # the post box, as posts.exact_post_boxes: 0 box, 1 empty, TIE, TOO_FAR
            for i in range(n):
                d = x[i] - center[i]
                phi = d + center[i]
                left = phi - spread[j, i]
                right = phi + spread[j, i]
                if not (np.isfinite(left) and np.isfinite(right)):
                    status = 1
                    break
                half = 0.5 * eta[i]
                shift = half - origin[i]
                a_i = (left + shift) / eta[i]
                b_i = (right + shift) / eta[i]
                if not periodic[i]:
                    low_edge = origin[i] - half
                    high_edge = last[i] + half
                    if abs(left - low_edge) <= _tolerance(a_i, tie) * eta[i] or \
                            abs(right - high_edge) <= _tolerance(b_i, tie) * eta[i]:
                        status = TIE
                    elif left <= low_edge or right >= high_edge:
                        status = 1
                        break
                if _near_integer(a_i, tie) or _near_integer(b_i, tie):
                    status = TIE
                lo[i] = np.int64(_clipped_floor(a_i))
                ext[i] = np.int64(_clipped_floor(b_i)) - lo[i] + 1
                if periodic[i]:
                    ext[i] = max(min(ext[i], counts[i]), 1)
                lo[i] -= multi[c, i]
            if status == 0:
                for i in range(n):
                    if lo[i] < INT16_MIN or lo[i] + ext[i] - 1 > INT16_MAX \
                            or ext[i] > UINT16_MAX:
                        status = TOO_FAR
            if status == 0:
                for i in range(n):
                    offset[row, i] = lo[i]
                    extent[row, i] = ext[i]
            elif status != 1:
                flags[row] = status


@njit(cache=True)
def successors(points, which, inputs, q, h, substeps, out):
    """x(tau) from each point (P, n) under input ``which[p]``: the kernel's RK4 (tests)."""
    P, n = points.shape
    for p in range(P):
        x = points[p].copy()
        k1 = np.empty(n)
        k2 = np.empty(n)
        k3 = np.empty(n)
        stage = np.empty(n)
        u, qj = inputs[which[p]], q[which[p]]
        _rk4_flow(x, u, qj, h, substeps, k1, k2, k3, stage)
        out[p] = x
