"""Forward-mode derivatives vectorized over many points, through any numpy-written function.

A :class:`ForwardJet` carries values (N,) and gradients (N, d) through a
function written with numpy operations (the plant's vector field, a path
constraint h(x, u)), so values and exact derivatives at N points come out of
one pass. The toolkit uses it where no symbolic form is translated: the
fallback of :mod:`systems.trajopt.dynamics` for plants whose symbolic
Jacobian has nodes the code generator does not write, the derivatives of path
constraints (:func:`systems.trajopt.path_check.path_jacobian`), and single
shooting. :func:`autodiff_wrapper` lifts a (values, Jacobian) function to the
float / AutoDiffXd form that ``MathematicalProgram.AddConstraint`` calls, and
:func:`block_pattern` gives its structural sparsity.
"""

from __future__ import annotations

import time

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

from systems.trajopt.sparse_constraint import CLOCK


class ForwardJet:
    """Forward-mode derivatives vectorized over segments: value (N,), gradient (N, d).

    The plant's vector field is written with numpy operations, so it runs on
    these unchanged (numpy dispatches ``np.sin`` etc. to ``__array_ufunc__``).
    Constants (floats, or (N,) float arrays) never get a zero gradient: that
    halves the work of the RK4 combinations.
    """

    __array_priority__ = 1000
    __slots__ = ("value", "gradient")

    def __init__(self, value, gradient):
        self.value = value
        self.gradient = gradient

    @staticmethod
    def elementwise(jet, other, operation):
        """jet (op) array of jets: numpy would otherwise treat the array as one constant."""
        out = [operation(jet, o) for o in other.ravel()]
        return np.array(out, dtype=object).reshape(other.shape)

    @staticmethod
    def _column(constant):
        return constant[:, None] if np.ndim(constant) == 1 else constant

    def __add__(self, other):
        if isinstance(other, ForwardJet):
            return ForwardJet(self.value + other.value, self.gradient + other.gradient)
        if isinstance(other, np.ndarray) and other.dtype == object:
            return ForwardJet.elementwise(self, other, ForwardJet.__add__)
        return ForwardJet(self.value + other, self.gradient)

    __radd__ = __add__

    def __sub__(self, other):
        if isinstance(other, ForwardJet):
            return ForwardJet(self.value - other.value, self.gradient - other.gradient)
        if isinstance(other, np.ndarray) and other.dtype == object:
            return ForwardJet.elementwise(self, other, ForwardJet.__sub__)
        return ForwardJet(self.value - other, self.gradient)

    def __rsub__(self, other):
        return ForwardJet(other - self.value, -self.gradient)

    def __neg__(self):
        return ForwardJet(-self.value, -self.gradient)

    def __mul__(self, other):
        if isinstance(other, ForwardJet):
            return ForwardJet(self.value * other.value, self.gradient * other.value[:, None]
                              + other.gradient * self.value[:, None])
        if isinstance(other, np.ndarray) and other.dtype == object:
            return ForwardJet.elementwise(self, other, ForwardJet.__mul__)
        return ForwardJet(self.value * other, self.gradient * ForwardJet._column(other))

    __rmul__ = __mul__

    def __truediv__(self, other):
        if isinstance(other, ForwardJet):
            return self * ForwardJet(1.0 / other.value,
                                     -other.gradient / (other.value**2)[:, None])
        if isinstance(other, np.ndarray) and other.dtype == object:
            return ForwardJet.elementwise(self, other, ForwardJet.__truediv__)
        return self * (1.0 / np.asarray(other, dtype=float))

    def __rtruediv__(self, other):
        inverse = ForwardJet(1.0 / self.value, -self.gradient / (self.value**2)[:, None])
        return inverse * other

    def __abs__(self):
        return ForwardJet(np.abs(self.value), np.sign(self.value)[:, None] * self.gradient)

    def __pow__(self, exponent):
        return ForwardJet(self.value**exponent,
                          (exponent * self.value ** (exponent - 1))[:, None] * self.gradient)

    _UNARY = {
        np.sin: (np.sin, np.cos),
        np.cos: (np.cos, lambda v: -np.sin(v)),
        np.exp: (np.exp, np.exp),
        np.tanh: (np.tanh, lambda v: 1.0 - np.tanh(v) ** 2),
        np.sqrt: (np.sqrt, lambda v: 0.5 / np.sqrt(v)),
        np.abs: (np.abs, np.sign),
    }
    _BINARY = {np.add: ("__add__", "__radd__"), np.subtract: ("__sub__", "__rsub__"),
               np.multiply: ("__mul__", "__rmul__"),
               np.true_divide: ("__truediv__", "__rtruediv__")}

    def __array_ufunc__(self, ufunc, method, *inputs, **kwargs):
        if method != "__call__" or kwargs:
            return NotImplemented
        if ufunc in ForwardJet._UNARY and len(inputs) == 1:
            f, df = ForwardJet._UNARY[ufunc]
            return ForwardJet(f(self.value), df(self.value)[:, None] * self.gradient)
        if ufunc is np.negative:
            return -self
        if ufunc in ForwardJet._BINARY and len(inputs) == 2:
            left, right = ForwardJet._BINARY[ufunc]
            a, b = inputs
            if isinstance(a, ForwardJet):
                return getattr(a, left)(b)
            return getattr(b, right)(a)
        return NotImplemented


def block_pattern(rows: np.ndarray, columns: np.ndarray) -> list[tuple[int, int]]:
    """Gradient sparsity: every row of segment k may depend on every column of segment k.

    Structural (a superset of the nonzeros at any point), so SNOPT never misses an entry.
    """
    return [(int(r), int(c)) for k in range(rows.shape[0]) for r in rows[k] for c in columns[k]]


def autodiff_wrapper(evaluate):
    """Lift a (values, Jacobian) function to Drake's float / AutoDiffXd evaluator form."""

    def wrapped(z):
        start = time.perf_counter()
        try:
            if z.dtype != object:
                return evaluate(np.asarray(z, dtype=float))[0]
            values, J = evaluate(ExtractValue(z).reshape(-1))
            seed = ExtractGradient(z)
            # Solvers seed with the identity: skip that product (slow through a threaded BLAS).
            if seed.shape != (z.size, z.size) or not np.array_equal(seed, np.eye(z.size)):
                J = J @ seed
            return InitializeAutoDiff(values, J).reshape(-1)
        finally:
            CLOCK.tick(start)

    return wrapped
