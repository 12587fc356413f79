r"""Hermite-Simpson's terms on the cubic Hermite state, for numeric-route plants, vectorized.

The state cost (Simpson's rule with the Hermite midpoint) and the path constraints between
knots of :mod:`systems.trajopt.hermite_simpson_collocation` evaluate the cubic Hermite state
of segment k at t_k + tau h,

.. math::

    x(\tau) = h_{00} x_k + h_{10}\,h f_k + h_{01} x_{k+1} + h_{11}\,h f_{k+1},\qquad
    \frac{\partial x}{\partial x_k} = h_{00} I + h_{10} h A_k,\quad
    \frac{\partial x}{\partial u_k} = h_{10} h B_k

(likewise for k + 1, and :math:`\partial x / \partial t_f = (h_{10} f_k + h_{11} f_{k+1})/N`),
which needs f. A symbolic plant writes them as Expressions; a numeric-route plant (a
MultibodyPlant evaluated by Drake) has none, so here they are evaluated for all segments at
once from f, A, B at the knots (:func:`~systems.trajopt.dynamics.dynamics_derivatives`, the
same evaluations as the defects'), with their exact gradients: the state cost as one
:class:`~systems.trajopt.sparse_constraint.GradientCost`, the path points as a
:class:`~systems.trajopt.sparse_constraint.SegmentConstraint`.
"""

from __future__ import annotations

import numpy as np

from systems.trajopt.dynamics import dynamics_derivatives
from systems.trajopt.path_check import path_jacobian
from systems.trajopt.problem import TrajectoryProblem
from systems.trajopt.sparse_constraint import GradientCost, SegmentConstraint


class _Segments:
    """Knot values, f, A, B at both ends of each segment, from rows of local variables."""

    def __init__(self, problem: TrajectoryProblem, values: np.ndarray, midpoint: bool):
        n, m, N = problem.n, problem.m, problem.num_segments
        self.xa, self.ua = values[:, :n], values[:, n:n + m]
        self.xb, self.ub = values[:, n + m:2 * n + m], values[:, 2 * n + m:2 * n + 2 * m]
        self.um = values[:, 2 * n + 2 * m:2 * n + 3 * m] if midpoint else None
        t_f = values[:, -1] if problem.free_final_time else np.full(len(values),
                                                                     problem.final_time)
        self.h = (t_f / N)[:, None]
        dynamics = dynamics_derivatives(problem.plant)
        S = len(values)
        F, A, B = dynamics(np.vstack([self.xa, self.xb]).T, np.vstack([self.ua, self.ub]).T)
        self.fa, self.fb = F.T[:S], F.T[S:]
        self.Aa, self.Ab, self.Ba, self.Bb = A[:S], A[S:], B[:S], B[S:]


def _hermite(problem, s: _Segments, tau: float, d: int):
    """x(tau) (S, n), u(tau) (S, m) and their Jacobians (S, n, d), (S, m, d) in the locals."""
    n, m = problem.n, problem.m
    h00, h10 = 2 * tau**3 - 3 * tau**2 + 1, tau**3 - 2 * tau**2 + tau
    h01, h11 = -2 * tau**3 + 3 * tau**2, tau**3 - tau**2
    h3 = s.h[:, :, None]
    x = h00 * s.xa + h10 * s.h * s.fa + h01 * s.xb + h11 * s.h * s.fb
    S, eye = len(x), np.eye(n)
    dx, du = np.zeros((S, n, d)), np.zeros((S, m, d))
    dx[:, :, :n] = h00 * eye + h10 * h3 * s.Aa
    dx[:, :, n:n + m] = h10 * h3 * s.Ba
    dx[:, :, n + m:2 * n + m] = h01 * eye + h11 * h3 * s.Ab
    dx[:, :, 2 * n + m:2 * n + 2 * m] = h11 * h3 * s.Bb
    if problem.free_final_time:
        dx[:, :, -1] = (h10 * s.fa + h11 * s.fb) / problem.num_segments
    weights = ((1 - tau, tau, 0.0) if s.um is None else
               (2 * (tau - 0.5) * (tau - 1), 2 * tau * (tau - 0.5), -4 * tau * (tau - 1)))
    u = weights[0] * s.ua + weights[1] * s.ub
    du[:, :, n:n + m] = weights[0] * np.eye(m)
    du[:, :, 2 * n + m:2 * n + 2 * m] = weights[1] * np.eye(m)
    if s.um is not None:
        u = u + weights[2] * s.um
        du[:, :, 2 * n + 2 * m:2 * n + 3 * m] = weights[2] * np.eye(m)
    return x, u, dx, du


def add_state_cost(p, problem: TrajectoryProblem, columns: np.ndarray) -> None:
    """sum_k h/6 (e_k'Qe_k + 4 e_m'Qe_m + e_k+1'Qe_k+1), e = x - x_g, with its gradient."""
    Q, g, n, m = problem.state_weight, problem.goal_point, problem.n, problem.m
    midpoint = p.Um is not None
    variables = p.variables
    d = columns.shape[1]

    def evaluate(z: np.ndarray):
        values = z[columns]
        s = _Segments(problem, values, midpoint)
        xm, _, dxm, _ = _hermite(problem, s, 0.5, d)
        ea, eb, em = s.xa - g, s.xb - g, xm - g
        quad = (np.einsum("ki,ij,kj->k", ea, Q, ea) + 4 * np.einsum("ki,ij,kj->k", em, Q, em)
                + np.einsum("ki,ij,kj->k", eb, Q, eb))
        h = s.h[:, 0]
        grad = 4 * np.einsum("ki,ij,kjd->kd", em, 2 * Q, dxm)
        grad[:, :n] += ea @ (2 * Q)
        grad[:, n + m:2 * n + m] += eb @ (2 * Q)
        grad *= (h / 6.0)[:, None]
        if problem.free_final_time:
            grad[:, -1] += quad / 6.0 / problem.num_segments
        gradient = np.zeros(variables.size)
        np.add.at(gradient, columns, grad)
        return float(np.sum(h / 6.0 * quad)), gradient

    p.prog.AddCost(GradientCost(variables.size, evaluate), variables,
                   description="state cost")


def add_path_points(p, problem: TrajectoryProblem, columns: np.ndarray) -> list:
    """h(x(t), u(t)) >= margin at the P points inside each segment, all segments at once."""
    P = problem.path_points_per_segment
    midpoint = p.Um is not None
    d = columns.shape[1]
    margins = problem.path_margins
    c = margins.size

    def evaluate(values: np.ndarray):
        s = _Segments(problem, values, midpoint)
        S = len(values)
        H, J = np.empty((S, P * c)), np.empty((S, P * c, d))
        for j in range(1, P + 1):
            x, u, dx, du = _hermite(problem, s, j / (P + 1), d)
            h, hx, hu = path_jacobian(problem, x, u)
            rows = slice((j - 1) * c, j * c)
            H[:, rows] = h
            J[:, rows] = hx @ dx + hu @ du
        return H, J

    constraint = SegmentConstraint(columns, np.ones((P * c, d), dtype=bool), evaluate,
                                   calls_per_evaluation=2)
    return constraint.add_to(p.prog, p.variables, np.tile(margins, P), np.inf,
                             "path between knots")
