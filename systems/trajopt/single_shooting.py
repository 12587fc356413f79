r"""Direct single shooting (paper eq. 2.2.2), for comparison with the other methods.

Only the held inputs u_0..u_{N-1} (eq. 2.2.1), t_f when free and x_0 when it
is free in an initial box are decision variables. The knots are the RK4 flow
from x_0 through every segment in turn,

.. math::

    x_{k+1} = \Phi_h(x_k, u_k),\quad h = t_f / N,

so each x_k depends on every earlier input; the bounds (2.2.2c), the path
constraints and the goal (2.2.2e) are imposed on these computed knots.
Derivatives are exact forward mode, propagated through the whole sequence:
with the plant's compiled dynamics, segment by segment from the RK4
sensitivities :math:`\Phi_x, \Phi_u, \Phi_{t_f}` of
:mod:`systems.trajopt.compiled_dynamics`,

.. math::

    \frac{dx_{k+1}}{dz} = \Phi_x \frac{dx_k}{dz} + \Phi_u \frac{du_k}{dz}
        + \Phi_{t_f} \frac{dt_f}{dz},

otherwise by forward-mode jets through the RK4 steps. There are no dynamics
defects, so ``Reference.max_defect`` is 0.
"""

from __future__ import annotations

import numpy as np
from pydrake.solvers import MathematicalProgram

from systems.errors import ParameterError
from systems.trajopt.dynamics import dynamics_derivatives
from systems.trajopt.forward_jet import ForwardJet, autodiff_wrapper
from systems.trajopt.guess import resample_guess
from systems.trajopt.multiple_shooting import dense_knots, rk4_flow
from systems.trajopt.options import SingleShootingOptions
from systems.trajopt.path_check import path_jacobian
from systems.trajopt.problem import TrajectoryProblem
from systems.trajopt.reference import Reference
from systems.trajopt.transcription import (
    add_box,
    add_final_input,
    add_final_time,
    assemble_reference,
    check_size,
    initial_guess,
    solve_program,
    timed_build,
)

METHOD = "single_shooting"


class _Layout:
    """Where u, t_f and x_0 sit in the decision vector z = [u (N m), t_f?, x_0?]."""

    def __init__(self, problem: TrajectoryProblem):
        self.N, self.n, self.m = problem.num_segments, problem.n, problem.m
        self.free_time = problem.free_final_time
        self.free_start = problem.initial_state is None
        self.size = self.N * self.m + int(self.free_time) + (self.n if self.free_start else 0)

    def seeds(self, problem: TrajectoryProblem, z: np.ndarray):
        """Jets of u_k (list of (m,) arrays), h and x_0, seeded with unit directions."""
        eye = np.eye(self.size)
        jets = [ForwardJet(np.array([z[i]]), eye[i][None, :]) for i in range(self.size)]
        u = [np.array(jets[k * self.m:(k + 1) * self.m], dtype=object) for k in range(self.N)]
        index = self.N * self.m
        if self.free_time:
            h = jets[index] * (1.0 / self.N)
            index += 1
        else:
            h = problem.final_time / self.N
        if self.free_start:
            x0 = np.array(jets[index:index + self.n], dtype=object)
        else:
            zero = ForwardJet(np.zeros(1), np.zeros((1, self.size)))
            x0 = np.array([zero + v for v in problem.initial_state], dtype=object)
        return u, h, x0


def _knot_function(problem: TrajectoryProblem, layout: _Layout, substeps: int):
    """z -> (x_1..x_N stacked, h(x_k, u_k) for k = 1..N-1 stacked) and its Jacobian."""
    compiled = dynamics_derivatives(problem.plant).compiled
    if compiled is not None:
        return _compiled_knot_function(problem, layout, substeps, compiled)
    return _jets_knot_function(problem, layout, substeps)


def _jets_knot_function(problem: TrajectoryProblem, layout: _Layout, substeps: int):
    """:func:`_knot_function` by forward jets through every RK4 step (any plant)."""

    def evaluate(z: np.ndarray):
        u, h, x = layout.seeds(problem, z)
        outputs = []
        for k in range(layout.N):
            x, _ = rk4_flow(problem, x, u[k], h, substeps, False)
            outputs.extend(x)
            if problem.path_constraints and k < layout.N - 1:
                outputs.extend(problem.path_values(x, u[k + 1]))
        values = np.array([o.value[0] for o in outputs])
        return values, np.vstack([o.gradient for o in outputs])

    return evaluate


def _compiled_knot_function(problem: TrajectoryProblem, layout: _Layout, substeps: int,
                            compiled):
    """:func:`_knot_function` by the chain rule of the module docstring over the compiled
    flow of each segment in turn."""
    N, n, m = layout.N, layout.n, layout.m
    t_column = N * m if layout.free_time else None
    x0_columns = slice(layout.size - n, layout.size) if layout.free_start else None
    rate = 1.0 / (N * substeps)

    def evaluate(z: np.ndarray):
        U = z[:N * m].reshape(N, m)
        t_f = z[t_column] if layout.free_time else problem.final_time
        x = z[x0_columns] if layout.free_start else np.asarray(problem.initial_state, float)
        dx = np.zeros((n, layout.size))
        if layout.free_start:
            dx[:, x0_columns] = np.eye(n)
        knots, slopes = np.empty((N, n)), np.empty((N, n, layout.size))
        for k in range(N):
            states, sensitivities = compiled.rk4(x[None, :], U[k:k + 1], t_f / N / substeps,
                                                 substeps, layout.free_time, rate)
            Z = sensitivities[-1, 0]
            x, dx = states[-1, 0], Z[:, :n] @ dx
            dx[:, k * m:(k + 1) * m] += Z[:, n:n + m]
            if layout.free_time:
                dx[:, t_column] += Z[:, -1]
            knots[k], slopes[k] = x, dx
        if not problem.path_constraints or N == 1:
            return knots.reshape(-1), slopes.reshape(N * n, layout.size)
        # h(x_k+1, u_k+1) after knot k (k < N - 1), all knots in one pass of the jets
        H, Hx, Hu = path_jacobian(problem, knots[:-1], U[1:])
        dH = Hx @ slopes[:-1]
        for k in range(N - 1):
            dH[k, :, (k + 1) * m:(k + 2) * m] += Hu[k]
        values = np.concatenate([knots[:-1], H], axis=1).reshape(-1)
        rows = np.concatenate([slopes[:-1], dH], axis=1).reshape(-1, layout.size)
        return np.concatenate([values, knots[-1]]), np.vstack([rows, slopes[-1]])

    return evaluate


def _cost_function(problem: TrajectoryProblem, layout: _Layout, substeps: int):
    """z -> running cost (RK4 quadrature state) + final cost, and its gradient."""

    def evaluate(z: np.ndarray):
        u, h, x = layout.seeds(problem, z)
        total = 0.0
        for k in range(layout.N):
            x, cost = rk4_flow(problem, x, u[k], h, substeps, True)
            total = cost + total
        total = problem.final_cost(x) + total
        return np.array([total.value[0]]), total.gradient

    return evaluate


def _constraint_bounds(problem: TrajectoryProblem) -> tuple[np.ndarray, np.ndarray]:
    lower, upper = [], []
    path_size = problem.path_values(problem.start_point, np.zeros(problem.m)).size
    for k in range(problem.num_segments):
        box = problem.goal_set if k == problem.num_segments - 1 else problem.state_box
        lower.append(box.lower)
        upper.append(box.upper)
        if path_size and k < problem.num_segments - 1:
            lower.append(problem.path_margins)
            upper.append(np.full(path_size, np.inf))
    return np.concatenate(lower), np.concatenate(upper)


def build_single_shooting(problem: TrajectoryProblem, options: SingleShootingOptions,
                          guess: Reference | None = None):
    """(program, layout, decision variables z) of eq. (2.2.2) with its initial guess set."""
    N, m = problem.num_segments, problem.m
    layout = _Layout(problem)
    prog = MathematicalProgram()
    inputs = prog.NewContinuousVariables(N, m, "u")
    _, t_f_var = add_final_time(prog, problem)
    parts = [inputs.reshape(-1)] + ([[t_f_var]] if t_f_var is not None else [])
    if layout.free_start:
        x0 = prog.NewContinuousVariables(problem.n, "x0")
        add_box(prog, problem.initial_box, x0, "initial state")
        parts.append(x0)
    z = np.concatenate(parts)
    for k in range(N):
        add_box(prog, problem.input_box, inputs[k], f"input bounds [{k}]")
    add_final_input(prog, problem, inputs[N - 1])
    lower, upper = _constraint_bounds(problem)
    prog.AddConstraint(autodiff_wrapper(_knot_function(problem, layout, options.substeps)),
                       lower, upper, z, description="shooting knots (state bounds, path, goal)")
    if problem.has_state_cost or np.any(problem.final_state_weight != 0):
        cost = autodiff_wrapper(_cost_function(problem, layout, options.substeps))
        prog.AddCost(lambda v: cost(v)[0], z, description="running and final cost")
    else:
        h = (t_f_var if t_f_var is not None else problem.final_time) / N
        for k in range(N):
            prog.AddCost(h * (inputs[k] @ problem.input_weight @ inputs[k]))
    t_guess, x_guess, u_mid = resample_guess(problem, guess, (np.arange(N) + 0.5) / N)
    prog.SetInitialGuess(inputs, u_mid.T)
    if t_f_var is not None:
        prog.SetInitialGuess(t_f_var, t_guess)
    if layout.free_start:
        prog.SetInitialGuess(x0, problem.start_point)
    return prog, layout, z


def solve_single_shooting(
    problem: TrajectoryProblem, options: SingleShootingOptions | None = None,
    guess: Reference | None = None,
) -> Reference:
    """Solve by direct single shooting; raises SolverFailedError on failure."""
    options = SingleShootingOptions() if options is None else options
    what = f"single shooting of {problem.name or 'problem'}"
    if problem.path_constraints and problem.path_points_per_segment:
        raise ParameterError(f"{what}: path_points_per_segment is not offered by single "
                             "shooting (its path constraints hold at the knots); use "
                             "collocation, orthogonal collocation or multiple shooting")
    layout = _Layout(problem)
    check_size(layout.size, problem.num_segments * problem.n, options.solver, what)
    (prog, layout, z), build_s = timed_build(lambda: build_single_shooting(problem, options, guess))
    outcome = solve_program(prog, initial_guess(prog), options.solver, what)
    values = np.asarray(outcome.result.GetSolution(z), dtype=float)
    inputs = values[:layout.N * layout.m].reshape(layout.N, layout.m)
    t_f = values[layout.N * layout.m] if layout.free_time else problem.final_time
    x0 = values[-problem.n:] if layout.free_start else problem.initial_state
    knots = dense_knots(problem, float(t_f), x0[None, :], inputs, options.substeps)
    return assemble_reference(problem, METHOD, knots, outcome, build_s, 0.0, options.solver)
