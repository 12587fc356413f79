r"""Hermite-Simpson defects and their exact Jacobian, for all segments in one numpy pass.

Knots x_k, u_k (k = 0..N), equal segments h = t_f / N, f_k = f(x_k, u_k),
A_k, B_k its Jacobians. The state is the cubic Hermite spline through the
knots with slopes f_k; its midpoint and the first-order-hold input there are

.. math::

    x_{m,k} = \tfrac12(x_k + x_{k+1}) + \tfrac{h}{8}(f_k - f_{k+1}),\qquad
    u_{m,k} = \tfrac12(u_k + u_{k+1}),

and the defect is the spline's midpoint slope minus the dynamics there,

.. math::

    c_k = -\frac{3}{2h}(x_k - x_{k+1}) - \tfrac14(f_k + f_{k+1}) - f(x_{m,k}, u_{m,k}).

With :math:`A_m, B_m` the Jacobians at the midpoint, the chain rule gives

.. math::

    \frac{\partial c_k}{\partial x_k} &= -\frac{3}{2h}I - \tfrac14 A_k
        - A_m\big(\tfrac12 I + \tfrac{h}{8}A_k\big), &
    \frac{\partial c_k}{\partial u_k} &= -\tfrac14 B_k - \tfrac{h}{8}A_m B_k - \tfrac12 B_m,\\
    \frac{\partial c_k}{\partial x_{k+1}} &= \frac{3}{2h}I - \tfrac14 A_{k+1}
        - A_m\big(\tfrac12 I - \tfrac{h}{8}A_{k+1}\big), &
    \frac{\partial c_k}{\partial u_{k+1}} &= -\tfrac14 B_{k+1} + \tfrac{h}{8}A_m B_{k+1}
        - \tfrac12 B_m,\\
    \frac{\partial c_k}{\partial h} &= \frac{3}{2h^2}(x_k - x_{k+1})
        - \tfrac18 A_m (f_k - f_{k+1}), & \frac{\partial h}{\partial t_f} &= \frac1N.

This is the transcription of Drake's DirectCollocation (the tests check the
two against each other). With a *midpoint input* (the separated Hermite-Simpson
form of OptimTraj, the paper's tool) u_{m,k} is a decision variable of its own
instead of the mean of the knot inputs: then the -B_m / 2 terms leave the knot
input columns and :math:`\partial c_k / \partial u_{m,k} = -B_m`.
"""

from __future__ import annotations

import numpy as np

from systems.trajopt.dynamics import DynamicsDerivatives
from systems.trajopt.problem import TrajectoryProblem


def hermite_simpson_defects(
    problem: TrajectoryProblem, times: np.ndarray, states: np.ndarray, inputs: np.ndarray,
    midpoint_inputs: np.ndarray | None = None,
) -> np.ndarray:
    """The midpoint defects c_k (n, N) of the module docstring, evaluated in floats."""
    f = problem.plant.f_batch(states.T, inputs.T).T
    h = np.diff(times)
    x_mid = 0.5 * (states[:, :-1] + states[:, 1:]) + h / 8.0 * (f[:, :-1] - f[:, 1:])
    u_mid = 0.5 * (inputs[:, :-1] + inputs[:, 1:]) if midpoint_inputs is None \
        else midpoint_inputs
    f_mid = problem.plant.f_batch(x_mid.T, u_mid.T).T
    slope_mid = -1.5 / h * (states[:, :-1] - states[:, 1:]) - 0.25 * (f[:, :-1] + f[:, 1:])
    return slope_mid - f_mid


def _bool_product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a.astype(np.int64) @ b.astype(np.int64)) > 0


def block_structure(dynamics: DynamicsDerivatives, free_time: bool, midpoint: bool = False
                    ) -> np.ndarray:
    """(n, 2n + 2m [+ m] [+ 1]) mask of the entries of [dc/dx_k, dc/du_k, dc/dx_k+1, dc/du_k+1,
    dc/du_m, dc/dt_f] that may be nonzero, from the structure of [A B] (boolean algebra of the
    formulas above)."""
    n = dynamics.n
    SA, SB = dynamics.mask[:, :n], dynamics.mask[:, n:]
    eye = np.eye(n, dtype=bool)
    dx = eye | SA | _bool_product(SA, eye | SA)
    du = SB | _bool_product(SA, SB)
    parts = [dx, du, dx, du] + ([SB] if midpoint else [])
    parts += [np.ones((n, 1), dtype=bool)] if free_time else []
    return np.hstack(parts)


def defects_and_blocks(dynamics: DynamicsDerivatives, values: np.ndarray, N: int,
                       free_time: bool, final_time: float | None = None, midpoint: bool = False
                       ) -> tuple[np.ndarray, np.ndarray]:
    """c (S, n) and the Jacobian blocks (S, n, 2n + 2m [+ m] [+ 1]) of S segments.

    ``values`` (S, 2n + 2m [+ m] [+ 1]) holds each segment's (x_k, u_k, x_k+1, u_k+1[, u_m]
    [, t_f]); a fixed t_f is ``final_time``.
    """
    n, m = dynamics.n, dynamics.m
    xa, ua = values[:, :n], values[:, n:n + m]
    xb, ub = values[:, n + m:2 * n + m], values[:, 2 * n + m:2 * (n + m)]
    um = values[:, 2 * (n + m):2 * (n + m) + m] if midpoint else 0.5 * (ua + ub)
    h = (values[:, -1] if free_time else np.full(values.shape[0], final_time)) / N
    hc, h3 = h[:, None], h[:, None, None]
    if np.array_equal(xb[:-1], xa[1:]) and np.array_equal(ub[:-1], ua[1:]):
        # consecutive segments share their knots: evaluate f once at the S + 1 knots
        F, A, B = dynamics(np.vstack([xa, xb[-1:]]).T, np.vstack([ua, ub[-1:]]).T)
        Fa, Aa, Ba, Fb, Ab, Bb = F[:, :-1], A[:-1], B[:-1], F[:, 1:], A[1:], B[1:]
    else:
        Fa, Aa, Ba = dynamics(xa.T, ua.T)
        Fb, Ab, Bb = dynamics(xb.T, ub.T)
    fa, fb = Fa.T, Fb.T
    x_mid = 0.5 * (xa + xb) + (hc / 8.0) * (fa - fb)
    Fm, Am, Bm = dynamics(x_mid.T, um.T)
    c = -1.5 / hc * (xa - xb) - 0.25 * (fa + fb) - Fm.T
    eye = np.eye(n)
    share = 0.0 if midpoint else 0.5  # u_m = (u_k + u_k+1) / 2 unless u_m is a variable
    blocks = [
        -1.5 / h3 * eye - 0.25 * Aa - Am @ (0.5 * eye + (h3 / 8.0) * Aa),
        -0.25 * Ba - (h3 / 8.0) * (Am @ Ba) - share * Bm,
        1.5 / h3 * eye - 0.25 * Ab - Am @ (0.5 * eye - (h3 / 8.0) * Ab),
        -0.25 * Bb + (h3 / 8.0) * (Am @ Bb) - share * Bm,
    ] + ([-Bm] if midpoint else [])
    if free_time:
        dh = 1.5 / hc**2 * (xa - xb) - 0.125 * (Am @ (fa - fb)[:, :, None])[:, :, 0]
        blocks.append((dh / N)[:, :, None])
    return c, np.concatenate(blocks, axis=2)
