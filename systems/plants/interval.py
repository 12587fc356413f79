"""Exact bounds of sin, cos and exp over an interval, for growth-bound matrices L(u)."""

from __future__ import annotations

import math


def _contains_point(lo: float, hi: float, offset: float, period: float) -> bool:
    """Whether [lo, hi] contains offset + k * period for some integer k."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return True
    k = math.ceil((lo - offset) / period)
    return offset + k * period <= hi


def max_abs_cos(lo: float, hi: float) -> float:
    """max |cos(s)| over s in [lo, hi]."""
    if _contains_point(lo, hi, 0.0, math.pi):
        return 1.0
    return max(abs(math.cos(lo)), abs(math.cos(hi)))


def max_abs_sin(lo: float, hi: float) -> float:
    """max |sin(s)| over s in [lo, hi]."""
    if _contains_point(lo, hi, 0.5 * math.pi, math.pi):
        return 1.0
    return max(abs(math.sin(lo)), abs(math.sin(hi)))


def max_cos(lo: float, hi: float) -> float:
    """max cos(s) over s in [lo, hi] (signed)."""
    if _contains_point(lo, hi, 0.0, 2.0 * math.pi):
        return 1.0
    return max(math.cos(lo), math.cos(hi))


def max_exp(lo: float, hi: float) -> float:
    """max exp(s) over s in [lo, hi]."""
    return math.exp(hi) if math.isfinite(hi) else math.inf
