"""PiecewisePolynomial as plain arrays, and the edits the tracker needs.

A Drake PiecewisePolynomial is exactly its breaks and, per segment, the
coefficients of each entry in local time t - t_k. Stored as arrays
(breaks (S+1,), coefficients (S, rows, cols, degree+1)) it saves to ``.npz``
without pickle and rebuilds bit for bit.

Beyond its last break a PiecewisePolynomial *extrapolates* its last segment;
it does not hold the end value. ``held_after`` appends a constant segment,
whose extrapolation is that constant for all later t.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.polynomial import Polynomial
from pydrake.trajectories import PiecewisePolynomial

from systems.errors import DimensionError

HOLD_SEGMENT_DURATION = 1.0
"""Length of the appended constant segment; any positive value gives the same values."""


def to_arrays(trajectory: PiecewisePolynomial) -> tuple[np.ndarray, np.ndarray]:
    """(breaks, coefficients) of a PiecewisePolynomial; lower degrees are zero-padded."""
    breaks = np.asarray(trajectory.get_segment_times(), dtype=float)
    segments, rows, cols = (
        trajectory.get_number_of_segments(), trajectory.rows(), trajectory.cols()
    )
    degree = max(trajectory.getSegmentPolynomialDegree(s) for s in range(segments))
    coefficients = np.zeros((segments, rows, cols, degree + 1))
    for s in range(segments):
        matrix = trajectory.getPolynomialMatrix(s)
        for i in range(rows):
            for j in range(cols):
                c = np.asarray(matrix[i, j].GetCoefficients(), dtype=float)
                coefficients[s, i, j, : c.size] = c
    return breaks, coefficients


def from_arrays(breaks, coefficients) -> PiecewisePolynomial:
    """The PiecewisePolynomial with these breaks and local-time coefficients."""
    breaks = np.asarray(breaks, dtype=float)
    coefficients = np.asarray(coefficients, dtype=float)
    if coefficients.ndim != 4 or coefficients.shape[0] != breaks.size - 1:
        raise DimensionError(
            f"coefficients must be (segments, rows, cols, degree + 1) with segments = "
            f"len(breaks) - 1 = {breaks.size - 1}, got {coefficients.shape}"
        )
    _, rows, cols, _ = coefficients.shape
    matrices = []
    for segment in coefficients:
        matrix = np.empty((rows, cols), dtype=object)
        for i in range(rows):
            for j in range(cols):
                matrix[i, j] = Polynomial(segment[i, j])
        matrices.append(matrix)
    return PiecewisePolynomial(matrices, breaks.tolist())


def scaled(trajectory: PiecewisePolynomial, factor: float) -> PiecewisePolynomial:
    """factor * trajectory (PiecewisePolynomial has no scalar product in pydrake)."""
    breaks, coefficients = to_arrays(trajectory)
    return from_arrays(breaks, factor * coefficients)


def held_after(trajectory: PiecewisePolynomial, value) -> PiecewisePolynomial:
    """``trajectory`` on its domain, then the constant ``value`` for every later time."""
    end = trajectory.end_time()
    constant = np.asarray(value, dtype=float).reshape(trajectory.rows(), trajectory.cols())
    breaks, coefficients = to_arrays(trajectory)
    tail = np.zeros((1,) + coefficients.shape[1:])
    tail[0, :, :, 0] = constant
    return from_arrays(
        np.append(breaks, end + HOLD_SEGMENT_DURATION), np.concatenate([coefficients, tail])
    )


def refined(trajectory: PiecewisePolynomial, breaks) -> tuple[np.ndarray, np.ndarray]:
    """(breaks, coefficients) of the same function on finer ``breaks``.

    ``breaks`` must contain the trajectory's own breaks' span; each new segment
    [b_j, b_j+1) lies in one old segment s and its local polynomial is the old
    one shifted by delta = b_j - t_s (Taylor shift, exact up to rounding):
    c'_k = sum_{i >= k} binom(i, k) c_i delta^(i - k).
    """
    old_breaks, coefficients = to_arrays(trajectory)
    new_breaks = np.asarray(breaks, dtype=float)
    segment = np.clip(np.searchsorted(old_breaks, new_breaks[:-1], side="right") - 1, 0,
                      old_breaks.size - 2)
    delta = new_breaks[:-1] - old_breaks[segment]
    old = coefficients[segment]  # (S', rows, cols, d + 1)
    degree = old.shape[-1] - 1
    shifted = np.zeros_like(old)
    for k in range(degree + 1):
        for i in range(k, degree + 1):
            shifted[..., k] += math.comb(i, k) * old[..., i] * (delta ** (i - k))[:, None, None]
    return new_breaks, shifted


def common_breaks(*trajectories: PiecewisePolynomial, resolution: float = 1e-9) -> np.ndarray:
    """Union of the trajectories' breaks, merging points closer than ``resolution``."""
    union = np.unique(np.concatenate([np.asarray(t.get_segment_times()) for t in trajectories]))
    keep = np.concatenate([[True], np.diff(union) > resolution])
    return union[keep]


def affine_combination(constant_terms, products) -> PiecewisePolynomial:
    """sum(constant_terms) + sum(A @ B for (A, B) in products), exactly, on common breaks.

    Each product multiplies the per-segment polynomial matrices (degrees add).
    """
    everything = list(constant_terms) + [t for pair in products for t in pair]
    breaks = common_breaks(*everything)
    pieces = [refined(t, breaks)[1] for t in constant_terms]
    for left, right in products:
        a, b = refined(left, breaks)[1], refined(right, breaks)[1]
        product = np.zeros(a.shape[:2] + (b.shape[2], a.shape[3] + b.shape[3] - 1))
        for i in range(a.shape[3]):
            for j in range(b.shape[3]):
                product[..., i + j] += np.einsum("srk,skc->src", a[..., i], b[..., j])
        pieces.append(product)
    degree = max(p.shape[-1] for p in pieces)
    total = np.zeros(pieces[0].shape[:3] + (degree,))
    for p in pieces:
        total[..., : p.shape[-1]] += p
    return from_arrays(breaks, total)
