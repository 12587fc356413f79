r"""Hermite-Simpson's terms on the cubic Hermite state, as numeric functions (numeric plants).

The state cost (Simpson's rule with the Hermite midpoint) and the path constraints between
knots of :mod:`systems.trajopt.hermite_simpson_collocation` evaluate the cubic Hermite state

.. math::

    x(\tau) = h_{00}(\tau) x_k + h_{10}(\tau)\,h f(x_k, u_k) + h_{01}(\tau) x_{k+1}
              + h_{11}(\tau)\,h f(x_{k+1}, u_{k+1}),

which needs f. On a symbolic plant they are Expressions; a numeric-route plant (a
MultibodyPlant evaluated by Drake) has none, so here each segment's term is a Python
function of its local variables (x_k, x_k+1, u_k, u_k+1[, u_m,k][, t_f]) that Drake calls
with floats or AutoDiffXd, f evaluated by the plant in the same scalar type.
"""

from __future__ import annotations

import numpy as np

from systems.trajopt.problem import TrajectoryProblem


def segment_variables(p, k: int) -> np.ndarray:
    """The local decision variables of segment k, in the order :func:`hermite_point` reads."""
    parts = [p.X[k], p.X[k + 1], p.U[k], p.U[k + 1]]
    if p.Um is not None:
        parts.append(p.Um[k])
    if p.t_f_var is not None:
        parts.append([p.t_f_var])
    return np.concatenate([np.ravel(part) for part in parts])


def hermite_point(problem: TrajectoryProblem, z, tau: float, midpoint: bool):
    """(x, u) at t_k + tau h from the local variables z of :func:`segment_variables`."""
    n, m = problem.n, problem.m
    xa, xb = z[:n], z[n:2 * n]
    ua, ub = z[2 * n:2 * n + m], z[2 * n + m:2 * n + 2 * m]
    t_f = problem.final_time if not problem.free_final_time else z[-1]
    h = t_f / problem.num_segments
    fa = problem.plant.vector_field(xa, ua)
    fb = problem.plant.vector_field(xb, ub)
    h00, h10 = 2 * tau**3 - 3 * tau**2 + 1, tau**3 - 2 * tau**2 + tau
    h01, h11 = -2 * tau**3 + 3 * tau**2, tau**3 - tau**2
    x = h00 * xa + h10 * h * fa + h01 * xb + h11 * h * fb
    if not midpoint:
        return x, (1 - tau) * ua + tau * ub
    um = z[2 * n + 2 * m:2 * n + 3 * m]
    return x, (2 * (tau - 0.5) * (tau - 1) * ua - 4 * tau * (tau - 1) * um
               + 2 * tau * (tau - 0.5) * ub)


def add_state_cost(p, problem: TrajectoryProblem) -> None:
    """h/6 (e_k'Qe_k + 4 e_m'Qe_m + e_k+1'Qe_k+1), e = x - x_g, per segment."""
    Q, g, n = problem.state_weight, problem.goal_point, problem.n
    midpoint = p.Um is not None

    def cost(z):
        t_f = problem.final_time if not problem.free_final_time else z[-1]
        h = t_f / problem.num_segments
        ea, eb = z[:n] - g, z[n:2 * n] - g
        em = hermite_point(problem, z, 0.5, midpoint)[0] - g
        return h / 6.0 * (ea @ Q @ ea + 4.0 * (em @ Q @ em) + eb @ Q @ eb)

    for k in range(problem.num_segments):
        p.prog.AddCost(cost, segment_variables(p, k), description=f"state cost [{k}]")


def add_path_points(p, problem: TrajectoryProblem) -> None:
    """h(x(t), u(t)) >= margin at the P points inside each segment."""
    P = problem.path_points_per_segment
    midpoint = p.Um is not None
    lower = problem.path_margins
    for j in range(1, P + 1):
        def values(z, tau=j / (P + 1)):
            x, u = hermite_point(problem, z, tau, midpoint)
            return problem.path_values(x, u)

        for k in range(problem.num_segments):
            p.prog.AddConstraint(values, lower, np.full(lower.size, np.inf),
                                 segment_variables(p, k), description=f"path [{k} + {j}/{P + 1}]")
