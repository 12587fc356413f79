r"""Orthogonal collocation of degree D on MathematicalProgram (paper eq. 2.2.4-2.2.5).

On segment k, [t_k, t_k + h] with h = t_f / N, the state is the degree-D
polynomial through the segment start (tau_0 = 0) and D collocation points
tau_1..tau_D in (0, 1]:

.. math::

    x_k^D(t_k + \tau h) = \sum_{j=0}^{D} \ell_j(\tau)\, x_{kj},

with Lagrange polynomials :math:`\ell_j` (eq. 2.2.4). The input is held,
u(t) = u_k on the segment (eq. 2.2.1). The constraints are

.. math::

    \sum_{j=0}^{D} \ell_j'(\tau_i)\, x_{kj} = h\, f(x_{ki}, u_k),\quad i = 1..D
    \qquad\text{(2.2.5c)},\qquad
    x_{k+1,0} = \sum_{j=0}^{D} \ell_j(1)\, x_{kj}\quad\text{(continuity)}.

Legendre-Gauss points are the roots of P_D mapped to (0, 1) (order 2D);
Radau IIA points are the roots of P_{D-1} - P_D (they include tau = 1, order
2D - 1), so the last point *is* the next segment's start. The running cost is
integrated by the quadrature of the points, exact for u'Ru.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import Polynomial
from numpy.polynomial import legendre as leg
from pydrake.math import eq
from pydrake.solvers import MathematicalProgram
from pydrake.symbolic import Expression

from systems.errors import ParameterError
from systems.trajopt.dynamics import dynamics_derivatives
from systems.trajopt.guess import resample_guess
from systems.trajopt.options import (
    COLLOCATION_POINTS,
    MAX_COLLOCATION_DEGREE,
    OrthogonalCollocationOptions,
)
from systems.trajopt.problem import TrajectoryProblem
from systems.trajopt.reference import Reference
from systems.trajopt.sparse_constraint import (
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


@dataclass(frozen=True)
class CollocationScheme:
    """Points tau_0 = 0 < tau_1 < ... < tau_D <= 1 and the matrices built on them.

    ``differentiation[i - 1, j]`` = l_j'(tau_i) for i = 1..D; ``continuity[j]``
    = l_j(1); ``weights[i - 1]`` = integral over [0, 1] of the Lagrange basis
    of the collocation points alone (the quadrature rule).
    """

    points: str
    degree: int
    tau: np.ndarray
    differentiation: np.ndarray
    continuity: np.ndarray
    weights: np.ndarray


def collocation_points(points: str, degree: int) -> np.ndarray:
    """tau_1..tau_D in (0, 1]: Legendre-Gauss roots of P_D, or Radau IIA roots of P_{D-1} - P_D."""
    if points not in COLLOCATION_POINTS:
        raise ParameterError(f"points must be one of {COLLOCATION_POINTS}, got {points!r}")
    if not 1 <= degree <= MAX_COLLOCATION_DEGREE:
        raise ParameterError(f"degree must be in 1..{MAX_COLLOCATION_DEGREE}, got {degree}")
    if points == "legendre":
        roots = leg.legroots(np.eye(degree + 1)[degree])
    else:
        roots = leg.legroots(np.eye(degree + 1)[degree - 1] - np.eye(degree + 1)[degree])
    tau = np.sort(0.5 * (np.real(roots) + 1.0))
    if points == "radau":
        tau[-1] = 1.0  # the root is exactly 1; remove rounding
    return tau


def _lagrange(nodes: np.ndarray, j: int) -> Polynomial:
    others = np.delete(nodes, j)
    if others.size == 0:
        return Polynomial([1.0])
    return Polynomial.fromroots(others) / np.prod(nodes[j] - others)


def collocation_scheme(points: str, degree: int) -> CollocationScheme:
    tau_c = collocation_points(points, degree)
    nodes = np.concatenate([[0.0], tau_c])
    basis = [_lagrange(nodes, j) for j in range(degree + 1)]
    differentiation = np.array([[b.deriv()(t) for b in basis] for t in tau_c])
    continuity = np.array([b(1.0) for b in basis])
    quadrature = [_lagrange(tau_c, i).integ() for i in range(degree)]
    weights = np.array([q(1.0) - q(0.0) for q in quadrature])
    return CollocationScheme(points, degree, nodes, differentiation, continuity, weights)


def _expr(variables) -> np.ndarray:
    return np.array([Expression(v) for v in np.ravel(variables)])


@dataclass
class _Program:
    prog: MathematicalProgram
    scheme: CollocationScheme
    t_f: object
    t_f_var: object
    knots: np.ndarray  # (N + 1, n) decision variables x_k
    inner: np.ndarray  # (N, D', n) collocation states that are not knots
    inputs: np.ndarray  # (N, m)
    dynamics: list


def _segment_states(p: _Program, k: int) -> list:
    """[x_k0, ..., x_kD] as variable vectors (Radau's last one is x_{k+1})."""
    states = [p.knots[k]] + list(p.inner[k])
    if p.scheme.points == "radau":
        states.append(p.knots[k + 1])
    return states


def _add_segment(p: _Program, problem: TrajectoryProblem, k: int, symbolic: bool) -> None:
    prog, s = p.prog, p.scheme
    h = p.t_f / problem.num_segments
    X = _segment_states(p, k)
    u = _expr(p.inputs[k])
    stacked = np.array([_expr(x) for x in X])  # (D + 1, n)
    state_cost = 0.0
    for i in range(1, s.degree + 1):
        if symbolic:
            f = problem.plant.vector_field(stacked[i], u)
            binding = prog.AddConstraint(eq(s.differentiation[i - 1] @ stacked - h * f, 0))
            binding.evaluator().set_description(f"collocation defect [{k}, {i}]")
            p.dynamics.append(binding)
        if problem.has_state_cost:
            e = stacked[i] - problem.goal_point
            state_cost = state_cost + s.weights[i - 1] * (e @ problem.state_weight @ e)
        if i < s.degree or s.points == "legendre":
            add_box(prog, problem.state_box, X[i], f"state bounds [{k}, {i}]")
            add_path_constraints(prog, problem, stacked[i], u, f"{k}, {i}")
    if problem.has_state_cost:
        prog.AddCost(h * state_cost).evaluator().set_description(f"state cost [{k}]")
    _add_path_points(p, problem, k, stacked, u)
    if s.points == "legendre":
        end = s.continuity @ stacked
        binding = prog.AddLinearEqualityConstraint(eq(end - _expr(p.knots[k + 1]), 0))
        binding.evaluator().set_description(f"continuity [{k}]")
        p.dynamics.append(binding)


def _add_path_points(p: _Program, problem: TrajectoryProblem, k: int, stacked, u) -> None:
    """h(x, u) >= 0 on the collocation polynomial at fractions j / (P + 1) of segment k."""
    P = problem.path_points_per_segment
    if not (problem.path_constraints and P):
        return
    taus = np.arange(1, P + 1) / (P + 1)
    for j, row in enumerate(lagrange_matrix(p.scheme.tau, taus)):
        add_path_constraints(p.prog, problem, row @ stacked, u, f"{k} + {j + 1}/{P + 1}")




def _defect_structure(p: _Program, problem: TrajectoryProblem, dynamics) -> np.ndarray:
    """(D, n, (D + 1) n + m [+ 1]) mask of the defect Jacobian block of one segment."""
    n, D = problem.n, p.scheme.degree
    SA, SB = dynamics.mask[:, :n], dynamics.mask[:, n:]
    mask = np.zeros((D, n, (D + 1) * n + problem.m + int(p.t_f_var is not None)), dtype=bool)
    for i in range(D):
        for j in range(D + 1):
            block = np.eye(n, dtype=bool) if p.scheme.differentiation[i, j] != 0 else \
                np.zeros((n, n), dtype=bool)
            mask[i, :, j * n:(j + 1) * n] = block | (SA if j == i + 1 else False)
        mask[i, :, (D + 1) * n:(D + 1) * n + problem.m] = SB
    if p.t_f_var is not None:
        mask[:, :, -1] = True
    return mask


def _add_generated_defects(p: _Program, problem: TrajectoryProblem) -> None:
    """All defects (2.2.5c), derivatives from the generated Jacobians of f, segments in chunks."""
    N, n, m, D = problem.num_segments, problem.n, problem.m, p.scheme.degree
    fixed = p.t_f_var is None
    dynamics = dynamics_derivatives(problem.plant)
    variables = np.concatenate([p.knots.reshape(-1), p.inner.reshape(-1), p.inputs.reshape(-1)]
                               + ([] if fixed else [[p.t_f_var]]))
    index = {v.get_id(): i for i, v in enumerate(variables)}
    local = [list(np.ravel(_segment_states(p, k))) + list(p.inputs[k])
             + ([] if fixed else [p.t_f_var]) for k in range(N)]
    columns = np.array([[index[v.get_id()] for v in row] for row in local])  # (N, d)
    mask = _defect_structure(p, problem, dynamics)
    Dm = p.scheme.differentiation
    eye = np.eye(n)

    def evaluate(values: np.ndarray):
        S = values.shape[0]
        nodes = values[:, :(D + 1) * n].reshape(S, D + 1, n)
        u = values[:, (D + 1) * n:(D + 1) * n + m]
        h = (np.full(S, problem.final_time) if fixed else values[:, -1]) / N
        F, A, B = dynamics(nodes[:, 1:].reshape(S * D, n).T, np.repeat(u, D, axis=0).T)
        F = F.T.reshape(S, D, n)
        g = np.einsum("ij,kjc->kic", Dm, nodes) - h[:, None, None] * F
        block = np.zeros((S, D, n, mask.shape[2]))
        for j in range(D + 1):
            block[:, :, :, j * n:(j + 1) * n] = Dm[None, :, j, None, None] * eye
        A = A.reshape(S, D, n, n)
        for i in range(D):
            block[:, i, :, (i + 1) * n:(i + 2) * n] -= h[:, None, None] * A[:, i]
        block[:, :, :, (D + 1) * n:(D + 1) * n + m] = -h[:, None, None, None] * B.reshape(
            S, D, n, m)
        if not fixed:
            block[:, :, :, -1] = -F / N
        return g.reshape(S, D * n), block.reshape(S, D * n, mask.shape[2])

    constraint = SegmentConstraint(columns, mask.reshape(D * n, -1), evaluate,
                                   calls_per_evaluation=2)
    p.dynamics.extend(constraint.add_to(p.prog, variables, 0.0, 0.0, "collocation defects"))


def build_orthogonal_collocation(
    problem: TrajectoryProblem, options: OrthogonalCollocationOptions,
    guess: Reference | None = None,
) -> _Program:
    """The NLP of the module docstring with its initial guess set."""
    N, n, m = problem.num_segments, problem.n, problem.m
    scheme = collocation_scheme(options.points, options.degree)
    prog = MathematicalProgram()
    t_f, t_f_var = add_final_time(prog, problem)
    inner_count = scheme.degree - (1 if scheme.points == "radau" else 0)
    knots = prog.NewContinuousVariables(N + 1, n, "x")
    if inner_count:
        inner = prog.NewContinuousVariables(N * inner_count, n, "xc").reshape(N, inner_count, n)
    else:
        inner = np.empty((N, 0, n), dtype=object)
    inputs = prog.NewContinuousVariables(N, m, "u")
    p = _Program(prog, scheme, t_f, t_f_var, knots, inner, inputs, [])
    symbolic = options.derivatives == "symbolic"
    for k in range(N):
        _add_segment(p, problem, k, symbolic)
        if k > 0:
            add_box(prog, problem.state_box, knots[k], f"state bounds [{k}]")
            add_path_constraints(prog, problem, _expr(knots[k]), _expr(inputs[k]), f"{k}")
    box = problem.input_box
    if np.any(np.isfinite(np.r_[box.lower, box.upper])):
        prog.AddBoundingBoxConstraint(np.tile(box.lower, N), np.tile(box.upper, N),
                                      inputs.reshape(-1)).evaluator().set_description(
                                          "input bounds")
    add_input_cost(p.prog, p.inputs, p.t_f_var, problem.num_segments,
                   np.kron(np.eye(problem.num_segments), problem.input_weight),
                   problem.final_time)
    if not symbolic:
        _add_generated_defects(p, problem)
    start, goal = problem.initial_set, problem.goal_set
    prog.AddBoundingBoxConstraint(start.lower, start.upper, knots[0]
                                  ).evaluator().set_description("initial state")
    prog.AddBoundingBoxConstraint(goal.lower, goal.upper, knots[N]
                                  ).evaluator().set_description("goal")
    add_final_input(prog, problem, inputs[N - 1])
    final_cost = problem.final_cost(_expr(knots[N]))
    if isinstance(final_cost, Expression):
        prog.AddCost(final_cost).evaluator().set_description("final cost")
    _set_guess(p, problem, guess)
    return p


def _node_fractions(scheme: CollocationScheme, N: int) -> np.ndarray:
    """(N, D + 1) fractions of t_f of every segment's nodes tau_0..tau_D."""
    return (np.arange(N)[:, None] + scheme.tau[None, :]) / N


def _set_guess(p: _Program, problem: TrajectoryProblem, guess: Reference | None) -> None:
    N = problem.num_segments
    fractions = _node_fractions(p.scheme, N)
    flat = np.append(fractions.reshape(-1), 1.0)
    t_f, x, u = resample_guess(problem, guess, flat)
    x_nodes = x[:, :-1].reshape(problem.n, N, p.scheme.degree + 1)
    u_nodes = u[:, :-1].reshape(problem.m, N, p.scheme.degree + 1)
    prog = p.prog
    if p.t_f_var is not None:
        prog.SetInitialGuess(p.t_f_var, t_f)
    prog.SetInitialGuess(p.knots[:N], x_nodes[:, :, 0].T)
    prog.SetInitialGuess(p.knots[N], x[:, -1])
    count = p.inner.shape[1]
    if count:
        values = np.transpose(x_nodes[:, :, 1:1 + count], (1, 2, 0))
        prog.SetInitialGuess(p.inner.reshape(-1), values.reshape(-1))
    prog.SetInitialGuess(p.inputs, u_nodes.mean(axis=2).T)


def lagrange_matrix(nodes: np.ndarray, taus: np.ndarray) -> np.ndarray:
    """L[i, j] = l_j(taus[i]): values of the segment polynomial at ``taus`` from its nodes."""
    basis = [_lagrange(nodes, j) for j in range(nodes.size)]
    return np.array([[b(t) for b in basis] for t in taus])


def _sample_fractions(scheme: CollocationScheme) -> np.ndarray:
    """Nodes and the midpoints between them (and up to tau = 1), in [0, 1)."""
    edges = np.append(scheme.tau, 1.0) if scheme.tau[-1] < 1.0 else scheme.tau
    mids = 0.5 * (edges[:-1] + edges[1:])
    return np.sort(np.concatenate([scheme.tau[scheme.tau < 1.0], mids]))


def _knots(p: _Program, problem: TrajectoryProblem, result) -> Knots:
    """Reference knots: the segment polynomials (eq. 2.2.4) sampled at every node and at the
    midpoints between nodes, so the cubic Hermite x_ref follows the polynomial closely.

    Returns the knots with held inputs."""
    N = problem.num_segments
    t_f = float(result.GetSolution(p.t_f_var)) if p.t_f_var is not None else problem.final_time
    taus = _sample_fractions(p.scheme)
    interpolation = lagrange_matrix(p.scheme.tau, taus)
    times, states, inputs = [], [], []
    for k in range(N):
        nodes = np.array([result.GetSolution(x) for x in _segment_states(p, k)])
        times.extend((k + taus) * t_f / N)
        states.extend(interpolation @ nodes)
        inputs.extend([result.GetSolution(p.inputs[k])] * taus.size)
    times.append(t_f)
    states.append(result.GetSolution(p.knots[N]))
    inputs.append(inputs[-1])
    return Knots(np.array(times), np.array(states).T, np.array(inputs).T, "zoh")


def solve_orthogonal_collocation(
    problem: TrajectoryProblem, options: OrthogonalCollocationOptions | None = None,
    guess: Reference | None = None,
) -> Reference:
    """Solve by orthogonal collocation of degree D; raises SolverFailedError on failure."""
    options = OrthogonalCollocationOptions() if options is None else options
    what = f"{options.points} collocation (D = {options.degree}) of {problem.name or 'problem'}"
    N, n, D = problem.num_segments, problem.n, options.degree
    inner = D - (1 if options.points == "radau" else 0)
    check_size((N + 1) * n + N * inner * n + N * problem.m + int(problem.free_final_time),
               N * D * n, options.solver, what)
    p, build_s = timed_build(lambda: build_orthogonal_collocation(problem, options, guess))
    outcome = solve_program(p.prog, initial_guess(p.prog), options.solver, what)
    defect = max_equality_residual(outcome.result, p.dynamics)
    method = f"orthogonal_{options.points}_D{options.degree}"
    return assemble_reference(problem, method, _knots(p, problem, outcome.result), outcome,
                              build_s, defect, options.solver)
