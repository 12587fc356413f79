r"""The RK4 flow of every shooting segment and its exact derivatives, in one numpy pass.

For segment k with held input u_k and step s = h / S (S substeps, h = t_f / N),
one RK4 step of z' = f(z, u) is

.. math::

    k_1 = f(z, u),\; k_2 = f(z + \tfrac s2 k_1, u),\; k_3 = f(z + \tfrac s2 k_2, u),\;
    k_4 = f(z + s k_3, u),\qquad z^+ = z + \tfrac s6 (k_1 + 2k_2 + 2k_3 + k_4).

Its derivative with respect to the segment's parameters p = (x_k, u_k, t_f)
follows by the chain rule, stage by stage (forward sensitivities,
:math:`Z = \partial z / \partial p`, starting from :math:`[I\;0\;0]`):

.. math::

    \partial k_i = A_i\,\partial z_i + B_i\,\partial u, \qquad
    Z^+ = Z + \tfrac s6 (\partial k_1 + 2\partial k_2 + 2\partial k_3 + \partial k_4)
          + \tfrac16 (k_1 + 2k_2 + 2k_3 + k_4)\,\partial s,

with :math:`\partial s / \partial t_f = 1 / (N S)`. All N segments advance
together: each stage is one call of the generated f, A, B at N points and a
batched (N, n, n) @ (N, n, d) product. A running cost
:math:`\dot c = u^\top R u + (x - x_g)^\top Q (x - x_g)` rides along as an
extra state when asked. Without that cost, a plant with compiled dynamics
(``dynamics.compiled``) runs the same recursion in its numba kernel
(:mod:`systems.trajopt.compiled_dynamics`), one call of machine code instead of
one numpy call per operation; the numpy form here is its independent check in the
tests.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from systems.trajopt.dynamics import DynamicsDerivatives
from systems.trajopt.problem import TrajectoryProblem


@dataclass(frozen=True)
class FlowSensitivity:
    """States after each substep (S + 1, N, n), their sensitivities (S + 1, N, n, d), and
    (with the cost) the segment cost integrals (N,) and their gradients (N, d)."""

    states: np.ndarray
    sensitivities: np.ndarray
    cost: np.ndarray | None
    cost_gradient: np.ndarray | None


def _stage(dynamics, problem, z, Z, u, du, with_cost):
    F, A, B = dynamics(z.T, u.T)
    k, dk = F.T, A @ Z + B @ du
    if not with_cost:
        return k, dk, None, None
    R, Q = problem.input_weight, problem.state_weight
    e = z - problem.goal_point
    kc = np.einsum("ki,ij,kj->k", u, R, u) + np.einsum("ki,ij,kj->k", e, Q, e)
    dkc = np.einsum("ki,kid->kd", 2.0 * e @ Q, Z) + (2.0 * u @ R) @ du
    return k, dk, kc, dkc


def rk4_sensitivity(dynamics: DynamicsDerivatives, problem: TrajectoryProblem,
                    X: np.ndarray, U: np.ndarray, h, substeps: int,
                    free_time: bool, with_cost: bool = False) -> FlowSensitivity:
    """Flow of segments starting at X (N, n) under held U (N, m) over h (a float or (N,)),
    with sensitivities to (x_k, u_k[, t_f]) (d = n + m [+ 1] columns)."""
    N, n = X.shape
    m = U.shape[1]
    d = n + m + int(free_time)
    step = np.broadcast_to(np.asarray(h, dtype=float) / substeps, (N,))
    rate = 1.0 / (problem.num_segments * substeps)  # d(step) / d(t_f)
    if getattr(dynamics, "compiled", None) is not None and not with_cost:
        states, sensitivities = dynamics.compiled.rk4(X, U, step, substeps, free_time, rate)
        return FlowSensitivity(states, sensitivities, None, None)
    s, s3 = step[:, None], step[:, None, None]
    ds = np.zeros(d)
    if free_time:
        ds[-1] = rate
    du = np.zeros((m, d))
    du[:, n:n + m] = np.eye(m)
    z, Z = X.copy(), np.zeros((N, n, d))
    Z[:, :, :n] = np.eye(n)
    c, C = np.zeros(N), np.zeros((N, d))
    states, sensitivities = [z], [Z]
    for _ in range(substeps):
        k1, d1, c1, e1 = _stage(dynamics, problem, z, Z, U, du, with_cost)
        k2, d2, c2, e2 = _stage(dynamics, problem, z + 0.5 * s * k1,
                                Z + 0.5 * s3 * d1 + 0.5 * k1[:, :, None] * ds, U, du, with_cost)
        k3, d3, c3, e3 = _stage(dynamics, problem, z + 0.5 * s * k2,
                                Z + 0.5 * s3 * d2 + 0.5 * k2[:, :, None] * ds, U, du, with_cost)
        k4, d4, c4, e4 = _stage(dynamics, problem, z + s * k3,
                                Z + s3 * d3 + k3[:, :, None] * ds, U, du, with_cost)
        slope = (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0
        Z = Z + s3 * (d1 + 2.0 * d2 + 2.0 * d3 + d4) / 6.0 + slope[:, :, None] * ds
        z = z + s * slope
        if with_cost:
            rate = (c1 + 2.0 * c2 + 2.0 * c3 + c4) / 6.0
            C = C + s * (e1 + 2.0 * e2 + 2.0 * e3 + e4) / 6.0 + rate[:, None] * ds
            c = c + step * rate
        states.append(z)
        sensitivities.append(Z)
    return FlowSensitivity(np.array(states), np.array(sensitivities),
                           c if with_cost else None, C if with_cost else None)
