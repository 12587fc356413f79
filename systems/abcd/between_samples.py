r"""The reach set of a (cell, input) over the whole sampling interval [0, tau] (between samples).

The abstraction's guarantee is about the sampled states x(k tau). With
``AbstractionOptions(inter_sample=True)`` a pair is also refused when some
state x(t), 0 <= t <= tau, could meet the avoid set or leave the domain. The
set of those states is covered by S boxes, one per RK4 substep
[t_k, t_{k+1}] (h = tau / S, the abstraction's own substeps):

.. math::

    B_k = \mathrm{hull}(x_k, x_{k+1}) \pm (m_k + \bar r_k + z), \qquad
    m_k = \max\Big(0, \frac{h G_k - |x_{k+1} - x_k|}{2}\Big), \qquad
    \bar r_k = e^{L^+ h} (\beta(t_k) + h w),

where x_k are the RK4 knots of the nominal trajectory from the cell centre,
r_k bounds the growth bound over the substep (``GrowthBound.interval_radii``),
z is the measurement error, and G_k bounds the nominal speed |x'_i| on the
substep. A coordinate moving at most at speed G between x_k and x_{k+1} never
leaves [min, max] by more than (h G - |x_{k+1} - x_k|) / 2, the margin m_k.

Assumptions, stated: as the abstraction itself, the RK4 knots are taken as
the nominal flow (their error is far below the cell size at the substeps
used); G_k is the largest of the step's four RK4 slope samples |k_1..k_4|
(the same RK4 model of the nominal flow). ``verify_controller`` checks the
result independently, with a finely integrated true flow between samples.

To keep the cost near one check per pair, the hull of all S boxes is checked
first; only pairs whose hull fails are integrated again and checked box by
box (a curved trajectory's hull can meet an obstacle its boxes avoid).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from systems.abcd.successor import RK4_BATCH, BatchVectorField, rk4_step

BoxCheck = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""ok(lower (P, n), upper (P, n)) -> (P,) bool: the box is in the domain, misses the avoid set."""


def _piece(x_before, x_after, largest, h, radius, z):
    """(lower, upper) of one substep's box B_k."""
    low = np.minimum(x_before, x_after)
    high = np.maximum(x_before, x_after)
    margin = np.maximum(0.0, 0.5 * (h * largest - (high - low)))
    margin += radius
    margin += z
    low -= margin
    high += margin
    return low, high


def interval_hull(f: BatchVectorField, X: np.ndarray, U: np.ndarray, tau: float,
                  substeps: int, radii: np.ndarray, which: np.ndarray, z: np.ndarray,
                  pieces: tuple[np.ndarray, np.ndarray] | None = None):
    """(hull lower, hull upper, x(tau)) of the boxes B_0..B_{S-1} from states X under inputs U.

    ``radii`` (M, S, n): r_k per input; ``which`` (P,): each row's input index.
    x(tau) is bit-identical to ``rk4_flow(f, X, U, tau, substeps)`` (the same steps).
    ``pieces``, two (P, S, n) arrays, receive every box when given.
    """
    h = float(tau) / int(substeps)
    x = np.array(X, dtype=float, copy=True)
    lower = np.full(x.shape, np.inf)
    upper = np.full(x.shape, -np.inf)
    for k in range(int(substeps)):
        before = x.copy()
        largest = rk4_step(f, x, U, h, slopes=True)
        low, high = _piece(before, x, largest, h, radii[which, k], z)
        np.minimum(lower, low, out=lower)
        np.maximum(upper, high, out=upper)
        if pieces is not None:
            pieces[0][:, k], pieces[1][:, k] = low, high
    return lower, upper, x


def pieces_pass(f: BatchVectorField, X: np.ndarray, U: np.ndarray, tau: float, substeps: int,
                radii: np.ndarray, which: np.ndarray, z: np.ndarray,
                box_ok: BoxCheck) -> np.ndarray:
    """(P,) bool: every box B_k of each row passes ``box_ok`` (rows integrated again)."""
    h = float(tau) / int(substeps)
    x = np.array(X, dtype=float, copy=True)
    ok = np.ones(x.shape[0], dtype=bool)
    for k in range(int(substeps)):
        before = x.copy()
        largest = rk4_step(f, x, U, h, slopes=True)
        low, high = _piece(before, x, largest, h, radii[which, k], z)
        ok &= box_ok(low, high)
    return ok


def hulls_and_displacements(f: BatchVectorField, points: np.ndarray, inputs: np.ndarray,
                            tau: float, substeps: int, radii: np.ndarray, z: np.ndarray,
                            chunk_pairs: int, keep_pieces: bool = False):
    """For every point (P, n) and input (M, m): hull lower, hull upper, x(tau) - p, each (P, M, n).

    The between-samples analogue of ``successor_displacements`` (same rows,
    same RK4 arithmetic, so the displacements are bit-identical to it).
    ``radii`` (M, S, n) from ``GrowthBound.interval_radii``. With
    ``keep_pieces`` a fourth item, the boxes B_k as two (P, M, S, n) arrays.
    """
    points = np.atleast_2d(np.asarray(points, dtype=float))
    inputs = np.atleast_2d(np.asarray(inputs, dtype=float))
    P, n = points.shape
    M, S = inputs.shape[0], int(substeps)
    lower = np.empty((P * M, n))
    upper = np.empty((P * M, n))
    displacement = np.empty((P * M, n))
    boxes = (np.empty((P * M, S, n)), np.empty((P * M, S, n))) if keep_pieces else None
    step = max(1, min(int(chunk_pairs), RK4_BATCH))
    for start in range(0, P * M, step):
        rows = np.arange(start, min(start + step, P * M))
        X = points[rows // M]
        which = rows % M
        part = None if boxes is None else (np.empty((rows.size, S, n)),
                                           np.empty((rows.size, S, n)))
        low, high, x = interval_hull(f, X, inputs[which], tau, substeps, radii, which, z, part)
        lower[rows], upper[rows], displacement[rows] = low, high, x - X
        if boxes is not None:
            boxes[0][rows], boxes[1][rows] = part
    shape = (P, M, n)
    out = (lower.reshape(shape), upper.reshape(shape), displacement.reshape(shape))
    if boxes is None:
        return out
    return out + ((boxes[0].reshape(P, M, S, n), boxes[1].reshape(P, M, S, n)),)
