r"""The growth bound beta(r, u) of eq. (4.1.15), one radius vector per input.

.. math::

    \beta(r, u) = e^{L(u)\tau} r + \int_0^\tau e^{L(u)s} w\, ds ,

with L(u) the matrix of eq. (4.1.16) (the plant's ``growth_bound_matrix``) and
w the disturbance bound of eq. (4.0.1). One matrix exponential of the
augmented (n+1) x (n+1) matrix

.. math::

    \exp\left(\begin{bmatrix} L & w \\ 0 & 0 \end{bmatrix}\tau\right)
    = \begin{bmatrix} e^{L\tau} & \int_0^\tau e^{Ls} w\, ds \\ 0 & 1 \end{bmatrix}

gives both terms (Van Loan's block trick). The exponential is our own
scaling-and-squaring Pade approximant (Higham 2005, degree 13; no scipy in the
Drake wheel); the tests check it against Drake's ``analysis.DiscreteTimeApproximation``
of a ``LinearSystem``.

Alternatively the caller gives its own ``radius_post(r, u) -> r'`` (SCOTS's
``radius_post`` lambda), evaluated once per input.

Between samples (``interval_radii``): the bound holds at every t in [0, tau],
beta(t) = e^{Lt} r + int_0^t e^{Ls} w ds. It need not be monotone in t (a
negative diagonal of L shrinks it), so over a substep [t_k, t_k + h] we use
the Metzler comparison e^{Ls} <= e^{L^+ s} <= e^{L^+ h} (0 <= s <= h) with
L^+ = L with its diagonal clipped at 0 (a nonnegative matrix, so e^{L^+ s} is
entrywise nondecreasing in s):

.. math::

    \max_{0 \le s \le h} \beta(t_k + s) \le e^{L^+ h} (\beta(t_k) + h w).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from systems.box import Box
from systems.errors import DimensionError, ParameterError, ParameterTypeError
from systems.validation import finite_array, instance_of, positive_integer, positive_real

RadiusPost = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""radius_post(r (n,), u (m,)) -> r' (n,): a user growth bound for one input."""

MatrixFunction = Callable[[np.ndarray, Box], np.ndarray]
"""L(u, box) -> (n, n), e.g. ``plant.growth_bound_matrix``."""

# Higham (2005), "The scaling and squaring method for the matrix exponential revisited", Table 2.3.
_PADE13_THETA = 5.371920351148152
_PADE13_COEFFICIENTS = (
    64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
    129060195264000.0, 10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0,
    40840800.0, 960960.0, 16380.0, 182.0, 1.0,
)


def expm(matrix) -> np.ndarray:
    """exp(A) by scaling and squaring with the degree-13 Pade approximant (Higham 2005).

    Accurate to a few ulps times the condition of the problem; A must be square and finite.
    """
    A = np.asarray(matrix, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise DimensionError(f"expm: the matrix must be square, got shape {A.shape}")
    if not np.all(np.isfinite(A)):
        raise ParameterError("expm: the matrix has non-finite entries")
    norm = np.linalg.norm(A, 1)
    squarings = max(0, int(np.ceil(np.log2(norm / _PADE13_THETA)))) if norm > 0 else 0
    A = A / 2.0**squarings
    b = _PADE13_COEFFICIENTS
    eye = np.eye(A.shape[0])
    A2 = A @ A
    A4 = A2 @ A2
    A6 = A4 @ A2
    U = A @ (A6 @ (b[13] * A6 + b[11] * A4 + b[9] * A2)
             + b[7] * A6 + b[5] * A4 + b[3] * A2 + b[1] * eye)
    V = A6 @ (b[12] * A6 + b[10] * A4 + b[8] * A2) + b[6] * A6 + b[4] * A4 + b[2] * A2 + b[0] * eye
    E = np.linalg.solve(V - U, V + U)
    for _ in range(squarings):
        E = E @ E
    return E


def growth_bound_operator(L, tau: float, w) -> tuple[np.ndarray, np.ndarray]:
    """(exp(L tau), int_0^tau exp(L s) w ds) from one exponential of [[L, w], [0, 0]] tau."""
    L = np.asarray(L, dtype=float)
    n = L.shape[0]
    w = np.asarray(w, dtype=float).reshape(-1)
    if L.shape != (n, n) or w.shape != (n,):
        raise DimensionError(f"growth bound: L is {L.shape}, w is {w.shape}; need (n, n), (n,)")
    augmented = np.zeros((n + 1, n + 1))
    augmented[:n, :n] = L
    augmented[:n, n] = w
    E = expm(augmented * float(tau))
    return E[:n, :n], E[:n, n]


@dataclass(frozen=True)
class GrowthBound:
    """How the post radius r' = beta(r, u) of each input is obtained (eq. 4.1.15).

    Give exactly one of ``matrix`` (with ``box``) or ``radius_post``.

    Attributes
    ----------
    matrix : callable, optional
        L(u, box), e.g. ``plant.growth_bound_matrix``; must satisfy eq. (4.1.16)
        on a convex set holding every trajectory piece of duration tau that
        starts in a cell of the domain.
    box : Box, optional
        That set, passed to ``matrix``.
    radius_post : callable, optional
        A user growth bound r' = radius_post(r, u) (SCOTS's ``radius_post``),
        disturbance included.
    disturbance_bound : ndarray (n,), optional
        w of eq. (4.0.1) with |w_i| <= disturbance_bound_i (``matrix`` form only).
    """

    matrix: MatrixFunction | None = None
    box: Box | None = None
    radius_post: RadiusPost | None = None
    disturbance_bound: np.ndarray | None = None

    def __post_init__(self):
        if (self.matrix is None) == (self.radius_post is None):
            raise ParameterError("GrowthBound: give exactly one of matrix=L(u, box) or "
                                 "radius_post=beta(r, u)")
        for name in ("matrix", "radius_post"):
            value = getattr(self, name)
            if value is not None and not callable(value):
                raise ParameterTypeError(f"GrowthBound.{name} must be callable, got "
                                         f"{type(value).__name__}")
        if self.box is not None:
            instance_of(self.box, "GrowthBound.box", Box)
        if self.disturbance_bound is not None:
            w = finite_array(self.disturbance_bound, "GrowthBound.disturbance_bound").reshape(-1)
            if np.any(w < 0):
                raise ParameterError(f"GrowthBound: disturbance_bound must be >= 0, got {w}")
            if self.radius_post is not None and np.any(w > 0):
                raise ParameterError("GrowthBound: with radius_post, include w in it and leave "
                                     "disturbance_bound=None")
            object.__setattr__(self, "disturbance_bound", w)

    def _matrix(self, u, n: int) -> np.ndarray:
        L = np.asarray(self.matrix(u, self.box), dtype=float)
        if L.shape != (n, n):
            raise DimensionError(f"GrowthBound: L(u) has shape {L.shape}, expected ({n}, {n})")
        if not np.all(np.isfinite(L)):
            raise ParameterError(f"GrowthBound: L(u) at u = {u.tolist()} has non-finite entries")
        return L

    def _disturbance(self, n: int) -> np.ndarray:
        w = np.zeros(n) if self.disturbance_bound is None else self.disturbance_bound
        if w.shape != (n,):
            raise DimensionError(f"GrowthBound: disturbance_bound has shape {w.shape}, the "
                                 f"state has dimension {n}")
        return w

    def radii(self, radius, inputs, tau: float) -> np.ndarray:
        """beta(radius, u) for every input row u: shape (M, n)."""
        inputs = np.atleast_2d(finite_array(inputs, "GrowthBound.radii: inputs"))
        r = finite_array(radius, "GrowthBound.radii: radius").reshape(-1)
        n = r.size
        tau = positive_real(tau, "GrowthBound.radii: tau")
        w = self._disturbance(n)
        out = np.empty((inputs.shape[0], n))
        for k, u in enumerate(inputs):
            if self.radius_post is not None:
                value = np.asarray(self.radius_post(r.copy(), u), dtype=float).reshape(-1)
                if value.shape != (n,):
                    raise DimensionError(f"GrowthBound: radius_post returned {value.shape}, "
                                         f"expected ({n},)")
                out[k] = value
                continue
            E, drift = growth_bound_operator(self._matrix(u, n), tau, w)
            out[k] = E @ r + drift
        if np.any(~np.isfinite(out)) or np.any(out < 0):
            raise ParameterError("GrowthBound: beta gave a negative or non-finite radius; L(u) "
                                 "must satisfy eq. (4.1.16)")
        return out

    def interval_radii(self, radius, inputs, tau: float, substeps: int) -> np.ndarray:
        """Bounds of beta(t, u) over each substep [k h, (k+1) h], h = tau / substeps: (M, S, n).

        See the module docstring; needs the matrix form (a ``radius_post``
        only knows beta at tau).
        """
        if self.matrix is None:
            raise ParameterError("GrowthBound.interval_radii: the between-samples bound needs "
                                 "the matrix form L(u); a radius_post only gives beta at tau")
        inputs = np.atleast_2d(finite_array(inputs, "GrowthBound.interval_radii: inputs"))
        r = finite_array(radius, "GrowthBound.interval_radii: radius").reshape(-1)
        n = r.size
        tau = positive_real(tau, "GrowthBound.interval_radii: tau")
        S = positive_integer(substeps, "GrowthBound.interval_radii: substeps")
        h = tau / S
        w = self._disturbance(n)
        out = np.empty((inputs.shape[0], S, n))
        for i, u in enumerate(inputs):
            L = self._matrix(u, n)
            off = L - np.diag(np.diag(L))
            if np.any(off < 0):
                raise ParameterError(f"GrowthBound: L(u) at u = {u.tolist()} is not Metzler "
                                     "(a negative off-diagonal entry); eq. (4.1.16) needs "
                                     "L_ij >= |D_j f_i|")
            nonnegative = off + np.diag(np.maximum(np.diag(L), 0.0))  # L^+
            upper = expm(nonnegative * h)
            for k in range(S):
                if k == 0:
                    beta = r
                else:
                    E, drift = growth_bound_operator(L, k * h, w)
                    beta = E @ r + drift
                out[i, k] = upper @ (beta + h * w)
        if np.any(~np.isfinite(out)) or np.any(out < 0):
            raise ParameterError("GrowthBound: the between-samples bound is negative or "
                                 "non-finite; L(u) must satisfy eq. (4.1.16)")
        return out
