r"""Interval arithmetic: enclosures of functions over intervals, vectorized over many intervals.

An interval is a pair ``(lo, hi)`` of float arrays of one shape (one entry per
box of a batch). Every function returns an enclosure: for each entry, all
values f(s) with s in [lo, hi] lie in the returned [lo', hi'].

Soundness in floating point: after each arithmetic operation the bounds move
outward to the next float (``np.nextafter``), after each library function
(sin, exp, pow, ...) by ``FUNCTION_ULPS`` ulps more, which covers numpy's
documented error of at most 4 ulp for its SIMD transcendental functions.
Where a critical point (an extremum of sin or cos, a pole of tan)
lies within a margin of 1e-9 (1 + |lo| + |hi|) of an interval, it counts as
inside: that can only make the enclosure larger.

Outside a function's domain (a division by an interval containing 0, log or
sqrt of an interval reaching below its domain, tan over a pole, asin of an
interval leaving [-1, 1], a negative base with a real exponent) the entry is
NaN: the caller decides (split the box, or report it). An undefined (NaN)
argument makes every function's result NaN.

Products follow the extended convention 0 * inf = 0 (the bound of a product of
a zero interval with an unbounded one is 0).

The scalar functions at the end (``max_abs_cos`` ...) are the exact maxima used
by the hand-written growth bounds of the paper's plants.
"""

from __future__ import annotations

import math

import numpy as np

ARITHMETIC_ULPS = 1
FUNCTION_ULPS = 8
_MARGIN = 1e-9
_TWO_PI = 2.0 * math.pi

Interval = tuple[np.ndarray, np.ndarray]


def outward(lo, hi, steps: int = ARITHMETIC_ULPS) -> Interval:
    """[lo, hi] moved at least ``steps`` floats outward (infinite bounds stay)."""
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    if steps > 1:
        with np.errstate(invalid="ignore"):
            # k ulps at once (the subtraction rounds, hence the nextafter below)
            lo = np.where(np.isfinite(lo), lo - steps * np.abs(np.spacing(lo)), lo)
            hi = np.where(np.isfinite(hi), hi + steps * np.abs(np.spacing(hi)), hi)
    return np.nextafter(lo, -np.inf), np.nextafter(hi, np.inf)


def _nan_where(mask, lo, hi) -> Interval:
    return np.where(mask, np.nan, lo), np.where(mask, np.nan, hi)


def _contains_point(lo, hi, offset: float, period: float):
    """Whether [lo, hi] (widened by the margin) contains offset + k period for an integer k."""
    finite = np.isfinite(lo) & np.isfinite(hi)
    margin = _MARGIN * (1.0 + np.abs(np.where(finite, lo, 0.0)) + np.abs(np.where(finite, hi,
                                                                                  0.0)))
    with np.errstate(invalid="ignore"):
        k = np.ceil((lo - margin - offset) / period)
        point = offset + k * period
        return ~finite | (hi - lo >= period) | (point <= hi + margin)


# -- arithmetic ------------------------------------------------------------------------


def add(a: Interval, b: Interval) -> Interval:
    return outward(a[0] + b[0], a[1] + b[1])


def negate(a: Interval) -> Interval:
    return -a[1], -a[0]


def _undefined(*intervals: Interval):
    """Where any of the intervals is NaN (undefined), as a boolean array."""
    mask = np.zeros(np.shape(intervals[0][0]), dtype=bool)
    for lo, hi in intervals:
        mask = mask | np.isnan(lo) | np.isnan(hi)
    return mask


def multiply(a: Interval, b: Interval) -> Interval:
    with np.errstate(invalid="ignore"):
        products = (a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1])
    # fmin/fmax skip the NaN of 0 * inf; NaN only remains where every product is NaN
    lo = np.fmin(np.fmin(products[0], products[1]), np.fmin(products[2], products[3]))
    hi = np.fmax(np.fmax(products[0], products[1]), np.fmax(products[2], products[3]))
    lo, hi = outward(lo, hi)
    undefined = _undefined(a, b)
    if np.any(undefined) or np.any(np.isnan(lo)):
        # an undefined factor stays undefined; else NaN was 0 * inf alone: the product is 0
        lo = np.where(undefined, np.nan, np.where(np.isnan(lo), 0.0, lo))
        hi = np.where(undefined, np.nan, np.where(np.isnan(hi), 0.0, hi))
    return lo, hi


def scale(c: float, a: Interval) -> Interval:
    """c * a for a constant c (one multiplication per bound)."""
    if c == 0.0:
        return _nan_where(_undefined(a), np.zeros_like(a[0]), np.zeros_like(a[1]))
    lo, hi = (c * a[0], c * a[1]) if c > 0 else (c * a[1], c * a[0])
    return outward(lo, hi)


def reciprocal(a: Interval) -> Interval:
    """1 / a; NaN where a contains 0."""
    contains_zero = (a[0] <= 0.0) & (a[1] >= 0.0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        lo, hi = outward(1.0 / a[1], 1.0 / a[0])
    return _nan_where(contains_zero, lo, hi)


def divide(a: Interval, b: Interval) -> Interval:
    """a / b; NaN where b contains 0."""
    return multiply(a, reciprocal(b))


def power_integer(a: Interval, k: int) -> Interval:
    """a ** k for an integer k (negative k: NaN where a contains 0)."""
    if k == 0:
        return _nan_where(_undefined(a), np.ones_like(a[0]), np.ones_like(a[0]))
    p = abs(int(k))
    with np.errstate(over="ignore"):
        lo_p, hi_p = a[0] ** p, a[1] ** p
    if p % 2 == 0:
        contains_zero = (a[0] <= 0.0) & (a[1] >= 0.0)
        lo = np.where(contains_zero, 0.0, np.minimum(lo_p, hi_p))
        hi = np.maximum(lo_p, hi_p)
        lo, hi = outward(lo, hi, FUNCTION_ULPS)
        lo = np.maximum(lo, 0.0)
    else:
        lo, hi = outward(lo_p, hi_p, FUNCTION_ULPS)
    return reciprocal((lo, hi)) if k < 0 else (lo, hi)


def power_real(a: Interval, p: float) -> Interval:
    """a ** p for a real non-integer p; NaN where a reaches below 0 (or 0 when p < 0)."""
    bad = a[0] < 0.0 if p > 0 else a[0] <= 0.0
    base = (np.where(bad, 1.0, a[0]), np.where(bad, 1.0, a[1]))
    with np.errstate(over="ignore", divide="ignore"):
        ends = (base[0] ** p, base[1] ** p) if p > 0 else (base[1] ** p, base[0] ** p)
    lo, hi = outward(ends[0], ends[1], FUNCTION_ULPS)
    return _nan_where(bad, np.maximum(lo, 0.0), hi)


def power(a: Interval, b: Interval) -> Interval:
    """a ** b for an interval exponent: exp(b log a), a > 0."""
    return exp(multiply(b, log(a)))


# -- monotone functions ------------------------------------------------------------------


def _increasing(function, a: Interval, lower: float = -np.inf, upper: float = np.inf):
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        lo, hi = outward(function(a[0]), function(a[1]), FUNCTION_ULPS)
    return np.clip(lo, lower, upper), np.clip(hi, lower, upper)


def exp(a: Interval) -> Interval:
    return _increasing(np.exp, a, 0.0)


def log(a: Interval) -> Interval:
    """NaN where a reaches 0 or below."""
    bad = a[0] <= 0.0
    lo, hi = _increasing(np.log, (np.where(bad, 1.0, a[0]), np.where(bad, 1.0, a[1])))
    return _nan_where(bad, lo, hi)


def sqrt(a: Interval) -> Interval:
    """NaN where a reaches below 0."""
    bad = a[0] < 0.0
    lo, hi = _increasing(np.sqrt, (np.where(bad, 0.0, a[0]), np.where(bad, 0.0, a[1])), 0.0)
    return _nan_where(bad, lo, hi)


def atan(a: Interval) -> Interval:
    return _increasing(np.arctan, a, -math.pi / 2 - 1e-15, math.pi / 2 + 1e-15)


def tanh(a: Interval) -> Interval:
    return _increasing(np.tanh, a, -1.0, 1.0)


def sinh(a: Interval) -> Interval:
    return _increasing(np.sinh, a)


def asin(a: Interval) -> Interval:
    """NaN where a leaves [-1, 1]."""
    bad = (a[0] < -1.0) | (a[1] > 1.0)
    lo, hi = _increasing(np.arcsin, (np.where(bad, 0.0, a[0]), np.where(bad, 0.0, a[1])))
    return _nan_where(bad, lo, hi)


def acos(a: Interval) -> Interval:
    """Decreasing: acos(a) = pi/2 - asin(a), exactly as an enclosure."""
    lo, hi = negate(asin(a))
    return add((lo, hi), (np.full_like(lo, math.pi / 2), np.full_like(hi, math.pi / 2)))


def cosh(a: Interval) -> Interval:
    contains_zero = (a[0] <= 0.0) & (a[1] >= 0.0)
    with np.errstate(over="ignore"):
        ends = np.cosh(a[0]), np.cosh(a[1])
    lo = np.where(contains_zero, 1.0, np.minimum(*ends))
    lo, hi = outward(lo, np.maximum(*ends), FUNCTION_ULPS)
    return np.maximum(lo, 1.0), hi


# -- periodic functions ------------------------------------------------------------------


def _periodic(function, a: Interval, maximum_at: float, minimum_at: float) -> Interval:
    has_max = _contains_point(a[0], a[1], maximum_at, _TWO_PI)
    has_min = _contains_point(a[0], a[1], minimum_at, _TWO_PI)
    finite = np.isfinite(a[0]) & np.isfinite(a[1])
    ends = function(np.where(finite, a[0], 0.0)), function(np.where(finite, a[1], 0.0))
    lo = np.where(has_min, -1.0, np.minimum(*ends))
    hi = np.where(has_max, 1.0, np.maximum(*ends))
    lo, hi = outward(lo, hi, FUNCTION_ULPS)
    return _nan_where(_undefined(a), np.clip(lo, -1.0, 1.0), np.clip(hi, -1.0, 1.0))


def sin(a: Interval) -> Interval:
    return _periodic(np.sin, a, math.pi / 2, -math.pi / 2)


def cos(a: Interval) -> Interval:
    return _periodic(np.cos, a, 0.0, math.pi)


def tan(a: Interval) -> Interval:
    """NaN where a contains a pole pi/2 + k pi."""
    bad = _contains_point(a[0], a[1], math.pi / 2, math.pi)
    lo, hi = _increasing(np.tan, (np.where(bad, 0.0, a[0]), np.where(bad, 0.0, a[1])))
    return _nan_where(bad, lo, hi)


def atan2(y: Interval, x: Interval) -> Interval:
    """atan2(y, x): atan(y / x) where x > 0, pi/2 - atan(x / y) where y > 0, ... else [-pi, pi]."""
    right = atan(divide(y, x))
    upper_half = atan(divide(x, y))
    half = np.full_like(y[0], math.pi / 2)
    above = add((half, half), negate(upper_half))
    below = add((-half, -half), negate(upper_half))
    lo = np.full_like(y[0], -math.pi)
    hi = np.full_like(y[0], math.pi)
    for mask, part in ((y[1] < 0.0, below), (y[0] > 0.0, above), (x[0] > 0.0, right)):
        lo = np.where(mask, part[0], lo)
        hi = np.where(mask, part[1], hi)
    lo, hi = outward(lo, hi)
    return _nan_where(_undefined(y, x), lo, hi)


# -- piecewise functions -----------------------------------------------------------------


def absolute(a: Interval) -> Interval:
    contains_zero = (a[0] <= 0.0) & (a[1] >= 0.0)
    ends = np.abs(a[0]), np.abs(a[1])
    return np.where(contains_zero, 0.0, np.minimum(*ends)), np.maximum(*ends)


def sign(a: Interval) -> Interval:
    return np.sign(a[0]), np.sign(a[1])


def minimum(a: Interval, b: Interval) -> Interval:
    return np.minimum(a[0], b[0]), np.minimum(a[1], b[1])


def maximum(a: Interval, b: Interval) -> Interval:
    return np.maximum(a[0], b[0]), np.maximum(a[1], b[1])


def select_larger(a: Interval, b: Interval, da: Interval, db: Interval) -> Interval:
    """d max(a, b): da where surely a > b, db where surely a < b, else the hull of both."""
    return _selected(lambda p, q: _select(a[0] > b[1], a[1] < b[0], p, q), a, b, da, db)


def select_smaller(a: Interval, b: Interval, da: Interval, db: Interval) -> Interval:
    """d min(a, b): da where surely a < b, db where surely a > b, else the hull of both."""
    return _selected(lambda p, q: _select(a[1] < b[0], a[0] > b[1], p, q), a, b, da, db)


def _select(first, second, da: Interval, db: Interval) -> Interval:
    lo = np.where(first, da[0], np.where(second, db[0], np.minimum(da[0], db[0])))
    hi = np.where(first, da[1], np.where(second, db[1], np.maximum(da[1], db[1])))
    return lo, hi


def _selected(chooser, a: Interval, b: Interval, da: Interval, db: Interval) -> Interval:
    lo, hi = chooser(da, db)
    return _nan_where(_undefined(a, b), lo, hi)  # max(a, b) itself undefined


def ceil(a: Interval) -> Interval:
    return np.ceil(a[0]), np.ceil(a[1])


def floor(a: Interval) -> Interval:
    return np.floor(a[0]), np.floor(a[1])


# -- exact scalar maxima used by hand-written growth bounds ------------------------------


def _contains(lo: float, hi: float, offset: float, period: float) -> bool:
    """Whether [lo, hi] contains offset + k * period for some integer k."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return True
    k = math.ceil((lo - offset) / period)
    return offset + k * period <= hi


def max_abs_cos(lo: float, hi: float) -> float:
    """max |cos(s)| over s in [lo, hi]."""
    if _contains(lo, hi, 0.0, math.pi):
        return 1.0
    return max(abs(math.cos(lo)), abs(math.cos(hi)))


def max_abs_sin(lo: float, hi: float) -> float:
    """max |sin(s)| over s in [lo, hi]."""
    if _contains(lo, hi, 0.5 * math.pi, math.pi):
        return 1.0
    return max(abs(math.sin(lo)), abs(math.sin(hi)))


def max_cos(lo: float, hi: float) -> float:
    """max cos(s) over s in [lo, hi] (signed)."""
    if _contains(lo, hi, 0.0, 2.0 * math.pi):
        return 1.0
    return max(math.cos(lo), math.cos(hi))


def max_exp(lo: float, hi: float) -> float:
    """max exp(s) over s in [lo, hi]."""
    return math.exp(hi) if math.isfinite(hi) else math.inf
