r"""Direct multiple shooting on MathematicalProgram (paper eq. 2.2.8), and the RK4 flow.

Decision variables: knots x_0..x_N, held inputs u_0..u_{N-1} (eq. 2.2.1) and,
when free, t_f. With h = t_f / N and S RK4 substeps of length h / S per
segment, the continuity defects are

.. math::

    x_{k+1} - \Phi_h(x_k, u_k) = 0, \qquad k = 0..N-1 \qquad\text{(2.2.8c)},

where :math:`\Phi_h` is the RK4 flow. The running cost rides along as an
extra quadrature state :math:`\dot c = \ell(x, u)` when there is a state
weight; otherwise :math:`\int u^\top R u\,dt = h\,u_k^\top R u_k` exactly.
Derivatives are exact: the RK4 flow and its forward sensitivities for all
segments in one numpy pass (:mod:`systems.trajopt.rk4_sensitivity`, from the
generated Jacobians of f), or RK4 on Drake AutoDiffXd per segment.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.solvers import MathematicalProgram
from pydrake.symbolic import Expression

from systems.errors import ParameterError
from systems.trajopt.dynamics import dynamics_derivatives
from systems.trajopt.guess import resample_guess
from systems.trajopt.options import MultipleShootingOptions
from systems.trajopt.path_check import path_jacobian
from systems.trajopt.problem import TrajectoryProblem
from systems.trajopt.reference import Reference
from systems.trajopt.rk4_sensitivity import rk4_sensitivity
from systems.trajopt.sparse_constraint import (
    GradientCost,
    SegmentConstraint,
    add_input_cost,
)
from systems.trajopt.transcription import (
    Knots,
    add_box,
    add_final_input,
    add_final_time,
    add_path_constraints,
    assemble_reference,
    check_size,
    initial_guess,
    max_equality_residual,
    solve_program,
    timed_build,
)

METHOD = "multiple_shooting"


def rk4_flow(problem: TrajectoryProblem, x, u, h, substeps: int, with_cost: bool):
    """Phi_h(x, u) by ``substeps`` RK4 steps, and the running cost integral over the segment.

    Works in any scalar type (float, AutoDiffXd, Expression). Without
    ``with_cost`` the cost is the exact h u'Ru of a held input plus 0 for Q.
    """
    n = problem.n
    step = h / substeps

    def rhs(z):
        xdot = problem.plant.vector_field(z[:n], u)
        if with_cost:
            return np.append(xdot, problem.running_cost(z[:n], u))
        return xdot

    z = np.append(np.asarray(x), 0.0 * x[0]) if with_cost else np.asarray(x)
    for _ in range(substeps):
        k1 = rhs(z)
        k2 = rhs(z + 0.5 * step * k1)
        k3 = rhs(z + 0.5 * step * k2)
        k4 = rhs(z + step * k3)
        z = z + step / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    if with_cost:
        return z[:n], z[n]
    return z, h * problem.running_cost(x, u)


def rk4_substates(problem: TrajectoryProblem, x0: np.ndarray, u: np.ndarray, h: float,
                  substeps: int) -> np.ndarray:
    """(substeps + 1, n) float states at the RK4 substep times of one segment."""
    out = [np.asarray(x0, dtype=float)]
    for _ in range(substeps):
        nxt, _ = rk4_flow(problem, out[-1], u, h / substeps, 1, False)
        out.append(np.asarray(nxt, dtype=float))
    return np.array(out)


@dataclass
class _Program:
    prog: MathematicalProgram
    t_f: object
    t_f_var: object
    knots: np.ndarray  # (N + 1, n)
    inputs: np.ndarray  # (N, m)
    dynamics: list


def _expr(variables) -> np.ndarray:
    return np.array([Expression(v) for v in np.ravel(variables)])


def _add_input_cost(p: _Program, problem: TrajectoryProblem, k: int) -> None:
    """h u_k'Ru_k, exact for a held input; polynomial, so Drake differentiates it."""
    h = p.t_f / problem.num_segments
    u = p.inputs[k]
    p.prog.AddCost(h * (u @ problem.input_weight @ u)
                   ).evaluator().set_description(f"running cost [{k}]")


def _local_columns(problem: TrajectoryProblem, fixed: bool) -> np.ndarray:
    """(N, d) program columns of each segment's directions (x_k, u_k, t_f)."""
    N, n, m = problem.num_segments, problem.n, problem.m
    k = np.arange(N)[:, None]
    columns = [k * n + np.arange(n), (N + 1) * n + k * m + np.arange(m)]
    if not fixed:
        columns.append(np.full((N, 1), (N + 1) * n + N * m))
    return np.hstack(columns)


def _split(problem: TrajectoryProblem, z: np.ndarray, fixed: bool):
    """Knots (N + 1, n), held inputs (N, m) and h of the decision vector z."""
    N, n, m = problem.num_segments, problem.n, problem.m
    X = z[:(N + 1) * n].reshape(N + 1, n)
    U = z[(N + 1) * n:(N + 1) * n + N * m].reshape(N, m)
    return X, U, (problem.final_time if fixed else z[-1]) / N


def _generated_defects(problem: TrajectoryProblem, substeps: int, fixed: bool
                       ) -> SegmentConstraint:
    """x_{k+1} - Phi(x_k, u_k) for each segment, local variables (x_k, u_k, x_k+1[, t_f])."""
    N, n, m = problem.num_segments, problem.n, problem.m
    dynamics = dynamics_derivatives(problem.plant)
    local = _local_columns(problem, fixed)
    next_knots = (np.arange(N)[:, None] + 1) * n + np.arange(n)
    columns = np.hstack([local[:, :n + m], next_knots] + ([] if fixed else [local[:, -1:]]))
    mask = np.ones((n, 2 * n + m + int(not fixed)), dtype=bool)
    mask[:, n + m:2 * n + m] = np.eye(n, dtype=bool)
    eye = np.eye(n)

    def evaluate(values: np.ndarray):
        S = values.shape[0]
        X, U = values[:, :n], values[:, n:n + m]
        h = (np.full(S, problem.final_time) if fixed else values[:, -1]) / N
        flow = rk4_sensitivity(dynamics, problem, X, U, h, substeps, not fixed)
        sensitivity = -flow.sensitivities[-1]
        block = np.concatenate([sensitivity[:, :, :n + m], np.broadcast_to(eye, (S, n, n)),
                                sensitivity[:, :, n + m:]], axis=2)
        return values[:, n + m:2 * n + m] - flow.states[-1], block

    return SegmentConstraint(columns, mask, evaluate, calls_per_evaluation=5 * substeps)


def _path_point_constraint(problem: TrajectoryProblem, substeps: int, fixed: bool
                           ) -> SegmentConstraint:
    """h(x, u_k) >= 0 at the RK4 substep states at fractions j / (P + 1) of each segment."""
    N, n, m, P = problem.num_segments, problem.n, problem.m, problem.path_points_per_segment
    if substeps % (P + 1):
        raise ParameterError(
            f"multiple shooting imposes path constraints at RK4 substep states: "
            f"path_points_per_segment + 1 = {P + 1} must divide MultipleShootingOptions."
            f"substeps = {substeps}; use substeps={(P + 1) * max(1, substeps // (P + 1))}")
    dynamics = dynamics_derivatives(problem.plant)
    columns = _local_columns(problem, fixed)
    c = problem.path_values(problem.start_point, np.zeros(m)).size
    picks = [j * substeps // (P + 1) for j in range(1, P + 1)]
    du = np.zeros((m, columns.shape[1]))
    du[:, n:n + m] = np.eye(m)

    def evaluate(values: np.ndarray):
        S = values.shape[0]
        X, U = values[:, :n], values[:, n:n + m]
        h = (np.full(S, problem.final_time) if fixed else values[:, -1]) / N
        flow = rk4_sensitivity(dynamics, problem, X, U, h, substeps, not fixed)
        states = flow.states[picks].reshape(P * S, n)
        H, Hx, Hu = path_jacobian(problem, states, np.tile(U, (P, 1)))
        Z = flow.sensitivities[picks].reshape(P * S, n, -1)
        J = Hx @ Z + Hu @ du
        # rows of segment s: points j = 1..P, each with its c components
        return (H.reshape(P, S, c).transpose(1, 0, 2).reshape(S, P * c),
                J.reshape(P, S, c, -1).transpose(1, 0, 2, 3).reshape(S, P * c, -1))

    mask = np.ones((P * c, columns.shape[1]), dtype=bool)
    return SegmentConstraint(columns, mask, evaluate, calls_per_evaluation=5 * substeps)


def _generated_cost(problem: TrajectoryProblem, substeps: int, fixed: bool) -> GradientCost:
    """sum_k integral l(x, u) dt over the RK4 flow (quadrature state) and its gradient."""
    N, n, m = problem.num_segments, problem.n, problem.m
    dynamics = dynamics_derivatives(problem.plant)
    columns = _local_columns(problem, fixed)
    num_vars = (N + 1) * n + N * m + (0 if fixed else 1)

    def evaluate(z: np.ndarray):
        X, U, h = _split(problem, z, fixed)
        flow = rk4_sensitivity(dynamics, problem, X[:-1], U, h, substeps, not fixed, True)
        gradient = np.zeros(num_vars)
        np.add.at(gradient, columns, flow.cost_gradient)
        return float(flow.cost.sum()), gradient

    return GradientCost(num_vars, evaluate)


def _add_generated_segments(p: _Program, problem: TrajectoryProblem, substeps: int) -> None:
    fixed = p.t_f_var is None
    variables = np.concatenate([p.knots.reshape(-1), p.inputs.reshape(-1)]
                               + ([] if fixed else [[p.t_f_var]]))
    constraint = _generated_defects(problem, substeps, fixed)
    p.dynamics.extend(constraint.add_to(p.prog, variables, 0.0, 0.0, "shooting defects"))
    if problem.path_constraints and problem.path_points_per_segment:
        margins = np.tile(problem.path_margins, problem.path_points_per_segment)
        _path_point_constraint(problem, substeps, fixed).add_to(
            p.prog, variables, margins, np.inf, "path constraints between knots")
    if problem.has_state_cost:
        p.prog.AddCost(_generated_cost(problem, substeps, fixed), variables,
                       description="running cost")
    else:
        add_input_cost(p.prog, p.inputs, p.t_f_var, problem.num_segments,
                       np.kron(np.eye(problem.num_segments), problem.input_weight),
                       problem.final_time)




def _add_autodiff_segment(p: _Program, problem: TrajectoryProblem, k: int,
                          substeps: int) -> None:
    n, m, N = problem.n, problem.m, problem.num_segments
    fixed = p.t_f_var is None
    with_cost = problem.has_state_cost

    def split(z):
        t_f = problem.final_time if fixed else z[2 * n + m]
        return z[:n], z[n:n + m], z[n + m:2 * n + m], t_f / N

    def defect(z):
        x, u, x_next, h = split(z)
        return x_next - rk4_flow(problem, x, u, h, substeps, with_cost)[0]

    def cost(z):
        x, u, _, h = split(z)
        return rk4_flow(problem, x, u, h, substeps, with_cost)[1]

    variables = np.concatenate([p.knots[k], p.inputs[k], p.knots[k + 1]]
                               + ([] if fixed else [[p.t_f_var]]))
    binding = p.prog.AddConstraint(defect, np.zeros(n), np.zeros(n), variables,
                                   description=f"shooting defect [{k}]")
    p.dynamics.append(binding)
    if with_cost:
        p.prog.AddCost(cost, variables, description=f"running cost [{k}]")
    else:
        _add_input_cost(p, problem, k)


def build_multiple_shooting(
    problem: TrajectoryProblem, options: MultipleShootingOptions, guess: Reference | None = None,
) -> _Program:
    """The NLP (2.2.8) with its initial guess set."""
    N, n, m = problem.num_segments, problem.n, problem.m
    prog = MathematicalProgram()
    t_f, t_f_var = add_final_time(prog, problem)
    knots = prog.NewContinuousVariables(N + 1, n, "x")
    inputs = prog.NewContinuousVariables(N, m, "u")
    p = _Program(prog, t_f, t_f_var, knots, inputs, [])
    if problem.path_points_per_segment and options.derivatives != "generated":
        raise ParameterError("MultipleShootingOptions: path_points_per_segment needs "
                             "derivatives='generated'")
    if options.derivatives == "generated":
        _add_generated_segments(p, problem, options.substeps)
    box = problem.input_box
    if np.any(np.isfinite(np.r_[box.lower, box.upper])):
        prog.AddBoundingBoxConstraint(np.tile(box.lower, N), np.tile(box.upper, N),
                                      inputs.reshape(-1)).evaluator().set_description(
                                          "input bounds")
    for k in range(N):
        if options.derivatives == "autodiff":
            _add_autodiff_segment(p, problem, k, options.substeps)
        if k > 0:
            add_box(prog, problem.state_box, knots[k], f"state bounds [{k}]")
            add_path_constraints(prog, problem, _expr(knots[k]), _expr(inputs[k]), f"{k}")
    start, goal = problem.initial_set, problem.goal_set
    prog.AddBoundingBoxConstraint(start.lower, start.upper, knots[0]
                                  ).evaluator().set_description("initial state")
    prog.AddBoundingBoxConstraint(goal.lower, goal.upper, knots[N]
                                  ).evaluator().set_description("goal")
    add_final_input(prog, problem, inputs[N - 1])
    final_cost = problem.final_cost(_expr(knots[N]))
    if isinstance(final_cost, Expression):
        prog.AddCost(final_cost).evaluator().set_description("final cost")
    t_guess, x_guess, u_guess = resample_guess(
        problem, guess, np.linspace(0.0, 1.0, N + 1))
    _, _, u_mid = resample_guess(problem, guess, (np.arange(N) + 0.5) / N)
    if t_f_var is not None:
        prog.SetInitialGuess(t_f_var, t_guess)
    prog.SetInitialGuess(knots, x_guess.T)
    prog.SetInitialGuess(inputs, u_mid.T)
    return p


def dense_knots(problem: TrajectoryProblem, t_f: float, knots: np.ndarray, inputs: np.ndarray,
                substeps: int) -> Knots:
    """Reference knots at every RK4 substep, with held inputs.

    ``knots`` is (N + 1, n) or just the start (1, n): segments are re-integrated
    from their own knot, so the reference is the NLP's model exactly.
    """
    N = inputs.shape[0]
    h = t_f / N
    times, states, held = [], [], []
    x = knots[0]
    for k in range(N):
        start = knots[k] if knots.shape[0] > k + 1 else x
        sub = rk4_substates(problem, start, inputs[k], h, substeps)
        times.extend(k * h + h * np.arange(substeps) / substeps)
        states.extend(sub[:-1])
        held.extend([inputs[k]] * substeps)
        x = sub[-1]
    times.append(t_f)
    states.append(knots[N] if knots.shape[0] == N + 1 else x)
    held.append(inputs[-1])
    return Knots(np.array(times), np.array(states).T, np.array(held).T, "zoh")


def solve_multiple_shooting(
    problem: TrajectoryProblem, options: MultipleShootingOptions | None = None,
    guess: Reference | None = None,
) -> Reference:
    """Solve by direct multiple shooting; raises SolverFailedError on failure."""
    options = MultipleShootingOptions() if options is None else options
    what = f"multiple shooting of {problem.name or 'problem'}"
    N, n = problem.num_segments, problem.n
    check_size((N + 1) * n + N * problem.m + int(problem.free_final_time), N * n,
               options.solver, what)
    p, build_s = timed_build(lambda: build_multiple_shooting(problem, options, guess))
    outcome = solve_program(p.prog, initial_guess(p.prog), options.solver, what)
    result = outcome.result
    t_f = float(result.GetSolution(p.t_f_var)) if p.t_f_var is not None else problem.final_time
    knots = np.asarray(result.GetSolution(p.knots), dtype=float).reshape(p.knots.shape)
    inputs = np.asarray(result.GetSolution(p.inputs), dtype=float).reshape(p.inputs.shape)
    defect = max_equality_residual(result, p.dynamics)
    return assemble_reference(problem, METHOD,
                              dense_knots(problem, t_f, knots, inputs, options.substeps),
                              outcome, build_s, defect, options.solver)
