r"""Hermite-Simpson direct collocation on MathematicalProgram (paper section 2.2.2).

Decision variables: knots x_0..x_N, inputs u_0..u_N (first-order hold) and,
when free, t_f; segments have equal length h = t_f / N. The defects
c_k = 0 (eq. 2.2.5c in Hermite-Simpson form) and their Jacobian are those of
:mod:`systems.trajopt.hermite_simpson_defects`, evaluated for all segments in one
numpy call (:class:`~systems.trajopt.sparse_constraint.SparseJacobianConstraint`)
with derivatives generated from the plant's symbolic form. The running cost is
integrated by Simpson's rule, exact for u'Ru under the first-order hold:

.. math::

    \int_{t_k}^{t_{k+1}} u^\top R u\,dt = \tfrac{h}{3}(u_k^\top R u_k +
    u_k^\top R u_{k+1} + u_{k+1}^\top R u_{k+1}),

a quadratic cost when t_f is fixed. ``CollocationOptions(derivatives="drake")``
solves the same NLP with Drake's DirectCollocation instead
(:mod:`systems.trajopt.direct_collocation_check`).

``CollocationOptions(midpoint_input=True)`` is the separated Hermite-Simpson
form of OptimTraj (the paper's tool): the midpoint inputs u_{m,k} are decision
variables, the input is the quadratic through (u_k, u_{m,k}, u_{k+1}) and the
cost is Simpson's rule :math:`\tfrac{h}{6}(u_k^\top R u_k + 4 u_{m,k}^\top R
u_{m,k} + u_{k+1}^\top R u_{k+1})`. It has more freedom, so its optimum costs
no more (the first-order hold's midpoint inputs are one of its choices). Its
Reference has knots at the segment ends and midpoints and the same quadratic
input.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.solvers import MathematicalProgram
from pydrake.symbolic import Expression

from systems.trajopt.direct_collocation_check import solve_drake_collocation
from systems.trajopt.dynamics import dynamics_derivatives
from systems.trajopt.guess import resample_guess
from systems.trajopt.hermite_numeric import add_path_points, add_state_cost
from systems.trajopt.hermite_simpson_defects import (
    block_structure,
    defects_and_blocks,
    hermite_simpson_defects,
)
from systems.trajopt.options import CollocationOptions
from systems.trajopt.problem import TrajectoryProblem
from systems.trajopt.reference import Reference
from systems.trajopt.sparse_constraint import SegmentConstraint, add_input_cost
from systems.trajopt.transcription import (
    Knots,
    add_box,
    add_final_input,
    add_final_time,
    add_path_constraints,
    assemble_reference,
    check_size,
    initial_guess,
    solve_program,
    timed_build,
)

METHOD = "collocation"
MIDPOINT_METHOD = "collocation_midpoint"


@dataclass
class _Program:
    prog: MathematicalProgram
    t_f: object
    t_f_var: object
    X: np.ndarray  # (N + 1, n) knot states
    U: np.ndarray  # (N + 1, m) knot inputs
    Um: np.ndarray | None  # (N, m) midpoint inputs (separated form) or None
    dynamics: list

    @property
    def all_inputs(self) -> np.ndarray:
        return self.U.reshape(-1) if self.Um is None else np.concatenate(
            [self.U.reshape(-1), self.Um.reshape(-1)])

    @property
    def variables(self) -> np.ndarray:
        """z = [x_0..x_N, u_0..u_N, u_m?, t_f?], the layout of the defect constraint's columns."""
        parts = [self.X.reshape(-1), self.all_inputs]
        return np.concatenate(parts + ([] if self.t_f_var is None else [[self.t_f_var]]))


def _local_columns(N: int, n: int, m: int, free_time: bool, midpoint: bool) -> np.ndarray:
    """(N, 2n + 2m [+ m] [+ 1]) columns of (x_k, u_k, x_k+1, u_k+1, u_m, t_f) in z."""
    k = np.arange(N)[:, None]
    u0 = (N + 1) * n
    parts = [k * n + np.arange(n), u0 + k * m + np.arange(m),
             (k + 1) * n + np.arange(n), u0 + (k + 1) * m + np.arange(m)]
    end = u0 + (N + 1) * m
    if midpoint:
        parts.append(end + k * m + np.arange(m))
        end += N * m
    if free_time:
        parts.append(np.full((N, 1), end))
    return np.hstack(parts)


def _defect_constraint(problem: TrajectoryProblem, midpoint: bool) -> SegmentConstraint:
    N, n, m = problem.num_segments, problem.n, problem.m
    free = problem.free_final_time
    dynamics = dynamics_derivatives(problem.plant)

    def evaluate(values: np.ndarray):
        return defects_and_blocks(dynamics, values, N, free, problem.final_time, midpoint)

    return SegmentConstraint(_local_columns(N, n, m, free, midpoint),
                             block_structure(dynamics, free, midpoint), evaluate,
                             calls_per_evaluation=3)


def simpson_weight(N: int, R: np.ndarray, midpoint: bool = False) -> np.ndarray:
    """W of the running cost h U'WU.

    First-order hold, U = [u_0..u_N]: sum_k (1/3)(u_k'Ru_k + u_k'Ru_k+1 + u_k+1'Ru_k+1);
    midpoint inputs, U = [u_0..u_N, u_m0..u_m,N-1]: sum_k (1/6)(u_k'Ru_k + 4 u_mk'Ru_mk +
    u_k+1'Ru_k+1).
    """
    m = R.shape[0]
    size = (N + 1) * m + (N * m if midpoint else 0)
    W = np.zeros((size, size))
    for k in range(N + 1):
        end = 1.0 if k in (0, N) else 2.0
        W[k * m:(k + 1) * m, k * m:(k + 1) * m] = end / (6.0 if midpoint else 3.0) * R
        if k < N and not midpoint:
            W[k * m:(k + 1) * m, (k + 1) * m:(k + 2) * m] = R / 6.0
            W[(k + 1) * m:(k + 2) * m, k * m:(k + 1) * m] = R / 6.0
        if k < N and midpoint:
            j = (N + 1 + k) * m
            W[j:j + m, j:j + m] = 4.0 / 6.0 * R
    return W


def _add_input_cost(p: _Program, problem: TrajectoryProblem) -> None:
    """h U'WU with Simpson's weights W (exact for u'Ru under the first-order hold)."""
    N = problem.num_segments
    add_input_cost(p.prog, p.all_inputs, p.t_f_var, N,
                   simpson_weight(N, problem.input_weight, p.Um is not None), problem.final_time)


def _expr(variables) -> np.ndarray:
    return np.array([Expression(v) for v in np.ravel(variables)])


def _hermite(problem: TrajectoryProblem, p: _Program, k: int, tau: float):
    """(x, u) Expressions of the cubic Hermite state and first-order-hold input at t_k + tau h."""
    h = p.t_f / problem.num_segments
    xa, xb, ua, ub = _expr(p.X[k]), _expr(p.X[k + 1]), _expr(p.U[k]), _expr(p.U[k + 1])
    fa, fb = problem.plant.vector_field(xa, ua), problem.plant.vector_field(xb, ub)
    h00, h10 = 2 * tau**3 - 3 * tau**2 + 1, tau**3 - 2 * tau**2 + tau
    h01, h11 = -2 * tau**3 + 3 * tau**2, tau**3 - tau**2
    x = h00 * xa + h10 * h * fa + h01 * xb + h11 * h * fb
    if p.Um is None:
        return x, (1 - tau) * ua + tau * ub
    um = _expr(p.Um[k])  # the quadratic through (0, u_k), (1/2, u_m), (1, u_k+1)
    return x, (2 * (tau - 0.5) * (tau - 1) * ua - 4 * tau * (tau - 1) * um
               + 2 * tau * (tau - 0.5) * ub)


def _add_state_cost(p: _Program, problem: TrajectoryProblem) -> None:
    """Simpson's rule on (x - x_g)'Q(x - x_g) with the Hermite midpoint (Expressions)."""
    if problem.plant.route == "numeric":
        return add_state_cost(p, problem, _local_columns(
            problem.num_segments, problem.n, problem.m, p.t_f_var is not None, p.Um is not None))
    Q, g = problem.state_weight, problem.goal_point
    h = p.t_f / problem.num_segments
    for k in range(problem.num_segments):
        xa, xb = _expr(p.X[k]) - g, _expr(p.X[k + 1]) - g
        x_mid = _hermite(problem, p, k, 0.5)[0] - g
        cost = h / 6.0 * (xa @ Q @ xa + 4.0 * (x_mid @ Q @ x_mid) + xb @ Q @ xb)
        p.prog.AddCost(cost).evaluator().set_description(f"state cost [{k}]")


def _add_bounds(p: _Program, problem: TrajectoryProblem) -> None:
    N = problem.num_segments
    prog = p.prog
    box = problem.input_box
    if np.any(np.isfinite(np.r_[box.lower, box.upper])):
        count = p.all_inputs.size // problem.m
        prog.AddBoundingBoxConstraint(np.tile(box.lower, count), np.tile(box.upper, count),
                                      p.all_inputs).evaluator().set_description("input bounds")
    for k in range(1, N):
        add_box(prog, problem.state_box, p.X[k], f"state bounds [{k}]")
    start, goal = problem.initial_set, problem.goal_set
    prog.AddBoundingBoxConstraint(start.lower, start.upper, p.X[0]
                                  ).evaluator().set_description("initial state")
    prog.AddBoundingBoxConstraint(goal.lower, goal.upper, p.X[N]
                                  ).evaluator().set_description("goal")
    add_final_input(prog, problem, p.U[N])


def _add_path(p: _Program, problem: TrajectoryProblem) -> None:
    """h(x, u) >= 0 at every knot and at the requested points inside each segment."""
    if not problem.path_constraints:
        return
    N, P = problem.num_segments, problem.path_points_per_segment
    for k in range(N + 1):
        add_path_constraints(p.prog, problem, _expr(p.X[k]), _expr(p.U[k]), f"{k}")
    if problem.plant.route == "numeric" and P:
        add_path_points(p, problem, _local_columns(N, problem.n, problem.m,
                                                   p.t_f_var is not None, p.Um is not None))
        return
    for k in range(N):
        for j in range(1, P + 1):
            x, u = _hermite(problem, p, k, j / (P + 1))
            add_path_constraints(p.prog, problem, x, u, f"{k} + {j}/{P + 1}")


def build_hermite_simpson(problem: TrajectoryProblem, guess: Reference | None = None,
                          midpoint: bool = False) -> _Program:
    """The NLP of the module docstring with its initial guess set."""
    N, n, m = problem.num_segments, problem.n, problem.m
    prog = MathematicalProgram()
    t_f, t_f_var = add_final_time(prog, problem)
    X = prog.NewContinuousVariables(N + 1, n, "x")
    U = prog.NewContinuousVariables(N + 1, m, "u")
    Um = prog.NewContinuousVariables(N, m, "um") if midpoint else None
    p = _Program(prog, t_f, t_f_var, X, U, Um, [])
    p.dynamics.extend(_defect_constraint(problem, midpoint).add_to(
        prog, p.variables, 0.0, 0.0, "collocation defects"))
    _add_input_cost(p, problem)
    if problem.has_state_cost:
        _add_state_cost(p, problem)
    final_cost = problem.final_cost(_expr(X[N]))
    if isinstance(final_cost, Expression):
        prog.AddCost(final_cost).evaluator().set_description("final cost")
    _add_bounds(p, problem)
    _add_path(p, problem)
    t_guess, x_guess, u_guess = resample_guess(problem, guess, np.linspace(0.0, 1.0, N + 1))
    if t_f_var is not None:
        prog.SetInitialGuess(t_f_var, t_guess)
    prog.SetInitialGuess(X, x_guess.T)
    prog.SetInitialGuess(U, u_guess.T)
    if midpoint:
        prog.SetInitialGuess(Um, resample_guess(problem, guess, (np.arange(N) + 0.5) / N)[2].T)
    return p


def solve_collocation(
    problem: TrajectoryProblem, options: CollocationOptions | None = None,
    guess: Reference | None = None,
) -> Reference:
    """Solve by Hermite-Simpson direct collocation; raises SolverFailedError on failure."""
    options = CollocationOptions() if options is None else options
    if options.derivatives == "drake":
        return solve_drake_collocation(problem, options, guess)
    N, n, m = problem.num_segments, problem.n, problem.m
    midpoint = options.midpoint_input
    what = f"collocation of {problem.name or 'problem'}"
    check_size((N + 1) * (n + m) + (N * m if midpoint else 0) + int(problem.free_final_time),
               N * n, options.solver, what)
    p, build_s = timed_build(lambda: build_hermite_simpson(problem, guess, midpoint))
    outcome = solve_program(p.prog, initial_guess(p.prog), options.solver, what)
    result = outcome.result
    t_f = float(result.GetSolution(p.t_f_var)) if p.t_f_var is not None else problem.final_time
    times = np.linspace(0.0, t_f, problem.num_segments + 1)
    states = np.asarray(result.GetSolution(p.X), dtype=float).reshape(p.X.shape).T
    inputs = np.asarray(result.GetSolution(p.U), dtype=float).reshape(p.U.shape).T
    mids = None if not midpoint else np.asarray(result.GetSolution(p.Um),
                                                dtype=float).reshape(p.Um.shape).T
    defects = hermite_simpson_defects(problem, times, states, inputs, mids)
    knots = Knots(times, states, inputs, "foh") if not midpoint else \
        _with_midpoints(problem, times, states, inputs, mids)
    return assemble_reference(problem, MIDPOINT_METHOD if midpoint else METHOD, knots, outcome,
                              build_s, float(np.max(np.abs(defects))), options.solver)


def _with_midpoints(problem: TrajectoryProblem, times, states, inputs, mids) -> Knots:
    """Knots at the segment ends and midpoints: x_m is the Hermite midpoint, u_m the variable."""
    f = problem.plant.f_batch(states.T, inputs.T).T
    h = np.diff(times)
    x_mid = 0.5 * (states[:, :-1] + states[:, 1:]) + h / 8.0 * (f[:, :-1] - f[:, 1:])
    K = 2 * times.size - 1
    all_times, all_states, all_inputs = np.empty(K), np.empty((problem.n, K)), \
        np.empty((problem.m, K))
    all_times[0::2], all_times[1::2] = times, 0.5 * (times[:-1] + times[1:])
    all_states[:, 0::2], all_states[:, 1::2] = states, x_mid
    all_inputs[:, 0::2], all_inputs[:, 1::2] = inputs, mids
    return Knots(all_times, all_states, all_inputs, "quadratic")
