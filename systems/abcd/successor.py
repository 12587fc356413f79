r"""The nominal successor phi(tau, c, u) of eq. (4.1.13), vectorized over cells x inputs.

Fixed-step classical Runge-Kutta 4 with ``substeps`` steps of tau / substeps
(SCOTS's ``runge_kutta_fixed4``), evaluated on arrays of N points at once.

Translation invariance: if f does not depend on the state components in a set
J (for a vehicle, the position), the flow commutes with shifts along J,
phi(tau, c + s e_j, u) = phi(tau, c, u) + s e_j. The successors of all cells
are then the successors of the grid's projection onto the other dimensions,
shifted: for SCOTS's vehicle 35 headings x 49 inputs instead of 91,035 cells x
49 inputs. ``invariant_dimensions`` reads J off the plant's symbolic vector
field (exact, not sampled).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from systems.errors import DimensionError
from systems.validation import positive_integer, positive_real

BatchVectorField = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""f(X (N, n), U (N, m)) -> Xdot (N, n), e.g. ``plant.f_batch``."""

RK4_BATCH = 1 << 14
"""Rows integrated at once: small enough that the RK4 temporaries stay in cache."""


def rk4_flow(f: BatchVectorField, X: np.ndarray, U: np.ndarray, tau: float,
             substeps: int) -> np.ndarray:
    """x(tau) from x(0) = X under constant U, by ``substeps`` RK4 steps (all rows at once)."""
    tau = positive_real(tau, "rk4_flow: tau")
    substeps = positive_integer(substeps, "rk4_flow: substeps")
    h = tau / substeps
    x = np.array(X, dtype=float, copy=True)
    for _ in range(substeps):
        rk4_step(f, x, U, h)
    if x.shape != np.shape(X):
        raise DimensionError(f"rk4_flow: f returned shape {x.shape}, expected {np.shape(X)}")
    return x


def rk4_step(f: BatchVectorField, x: np.ndarray, U: np.ndarray, h: float,
             slopes: bool = False) -> np.ndarray | None:
    """One classical RK4 step of length h, in place on x (N, n).

    With ``slopes`` returns max(|k1|, |k2|, |k3|, |k4|) per row and component:
    the largest of the step's four slope samples (used between samples).
    """
    k1 = f(x, U)
    if k1.shape != x.shape:
        raise DimensionError(f"rk4: f returned shape {k1.shape}, expected {x.shape}")
    k2 = f(x + (0.5 * h) * k1, U)
    k3 = f(x + (0.5 * h) * k2, U)
    k4 = f(x + h * k3, U)
    largest = None
    if slopes:
        largest = np.maximum(np.maximum(np.abs(k1), np.abs(k2)),
                             np.maximum(np.abs(k3), np.abs(k4)))
    k2 += k3
    k2 *= 2.0
    k1 += k2
    k1 += k4
    x += (h / 6.0) * k1
    return largest


def invariant_dimensions(plant) -> tuple[int, ...]:
    """State dimensions on which the plant's vector field does not depend (exact, symbolic;
    none claimed for a numeric-route plant, whose f has no Expressions to read)."""
    if plant.route == "numeric":
        return ()
    x_vars, _, f_expr = plant.symbolic_dynamics
    used = set()
    for expr in f_expr:
        used |= {v.get_id() for v in expr.GetVariables()}
    return tuple(j for j, v in enumerate(x_vars) if v.get_id() not in used)


def successor_displacements(f: BatchVectorField, points: np.ndarray, inputs: np.ndarray,
                            tau: float, substeps: int, chunk_points: int = 1 << 18) -> np.ndarray:
    """phi(tau, p, u) - p for every point p (P, n) and input u (M, m): shape (P, M, n).

    Rows are processed ``chunk_points`` (point, input) pairs at a time to bound
    the RK4 temporaries (about 7 arrays of chunk x n floats).
    """
    points = np.atleast_2d(np.asarray(points, dtype=float))
    inputs = np.atleast_2d(np.asarray(inputs, dtype=float))
    P, n = points.shape
    M = inputs.shape[0]
    out = np.empty((P, M, n))
    flat = out.reshape(P * M, n)
    step = max(1, min(int(chunk_points), RK4_BATCH))
    for start in range(0, P * M, step):
        rows = np.arange(start, min(start + step, P * M))
        X = points[rows // M]
        flat[rows] = rk4_flow(f, X, inputs[rows % M], tau, substeps) - X
    return out
