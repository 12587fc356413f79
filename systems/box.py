"""Axis-aligned boxes [lower, upper] in R^n, the one set type shared by every stage.

Used for state and input bounds of plants, goal boxes of trajectory problems,
grid domains and tube cells of the abstraction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from systems.errors import DimensionError, ParameterError
from systems.validation import real_array

_BOX_FIX = "give numbers (e.g. Box([-1, 0], [1, 2])), not strings"


@dataclass(frozen=True)
class Box:
    """The closed hyper-interval [[lower, upper]] of eq. (4.1.8).

    Parameters
    ----------
    lower, upper : array_like, shape (n,)
        Corner vectors of real numbers with ``lower <= upper`` componentwise.
        Infinite entries are allowed (an unbounded side); NaN is not, nor are
        strings (ParameterTypeError naming the argument).
    """

    lower: np.ndarray
    upper: np.ndarray

    def __init__(self, lower, upper):
        lo = np.atleast_1d(real_array(lower, "Box lower", _BOX_FIX))
        hi = np.atleast_1d(real_array(upper, "Box upper", _BOX_FIX))
        if lo.ndim != 1 or lo.shape != hi.shape:
            raise DimensionError(
                f"Box: lower has shape {lo.shape} and upper {hi.shape}; both must be (n,)"
            )
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)):
            raise ParameterError("Box: lower and upper must not contain NaN")
        bad = np.flatnonzero(lo > hi)
        if bad.size:
            i = int(bad[0])
            raise ParameterError(
                f"Box: lower[{i}] = {lo[i]} > upper[{i}] = {hi[i]}; bounds are inverted, swap them"
            )
        lo.setflags(write=False)
        hi.setflags(write=False)
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)

    @classmethod
    def around(cls, center, radius) -> Box:
        """The box ``center +- radius`` (radius a scalar or a vector)."""
        c = np.atleast_1d(real_array(center, "Box.around center"))
        r = real_array(radius, "Box.around radius")
        if r.ndim > 1 or r.size not in (1, c.size):
            raise DimensionError(f"Box.around: radius must be one number or one per component "
                                 f"of center ({c.size}), got shape {r.shape}")
        r = np.broadcast_to(r, c.shape)
        if np.any(r < 0):
            raise ParameterError(f"Box.around: radius must be >= 0, got {r}")
        return cls(c - r, c + r)

    @property
    def dim(self) -> int:
        return int(self.lower.size)

    @property
    def center(self) -> np.ndarray:
        return 0.5 * (self.lower + self.upper)

    @property
    def width(self) -> np.ndarray:
        return self.upper - self.lower

    @property
    def is_bounded(self) -> bool:
        return bool(np.all(np.isfinite(self.lower)) and np.all(np.isfinite(self.upper)))

    def contains(self, points, tolerance: float = 0.0):
        """True where a point (shape (n,) or (N, n)) lies in the box, up to ``tolerance``."""
        p = np.asarray(points, dtype=float)
        if p.shape[-1] != self.dim:
            raise DimensionError(
                f"Box.contains: points have {p.shape[-1]} components, box has {self.dim}"
            )
        inside = (p >= self.lower - tolerance) & (p <= self.upper + tolerance)
        return np.all(inside, axis=-1)

    def sample(self, rng: np.random.Generator, count: int) -> np.ndarray:
        """``count`` points drawn uniformly in the box (it must be bounded)."""
        if not self.is_bounded:
            raise ParameterError("Box.sample: the box is unbounded; give finite bounds")
        return rng.uniform(self.lower, self.upper, size=(int(count), self.dim))

    def __eq__(self, other) -> bool:
        return (
            isinstance(other, Box)
            and np.array_equal(self.lower, other.lower)
            and np.array_equal(self.upper, other.upper)
        )

    def __hash__(self) -> int:
        return hash((self.lower.tobytes(), self.upper.tobytes()))

    def __repr__(self) -> str:
        return f"Box(lower={self.lower.tolist()}, upper={self.upper.tolist()})"
