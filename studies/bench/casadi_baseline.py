r"""The CasADi + IPOPT baseline of ``studies.bench.trajopt``: same transcriptions, exact Hessians.

Each transcription is written the way ``systems.trajopt`` writes it, so the
two sides solve the same NLP from the same straight-line guess and only the
machinery differs:

- ``collocation``: Hermite-Simpson on N + 1 knots (x_k, u_k), first-order-hold
  input, the midpoint defect of ``systems.trajopt.hermite_simpson_defects`` and Simpson's
  rule for the cost, exact for u'Ru under the first-order hold;
- ``collocation_midpoint``: the same with the midpoint inputs as variables
  (OptimTraj's separated form), cost h/6 (u_k'Ru_k + 4 u_m'Ru_m + u_k+1'Ru_k+1);
- ``legendre_D3`` / ``radau_D3``: orthogonal collocation of degree 3 with a held
  input per segment, the matrices of ``systems.trajopt.orthogonal``;
- ``multiple_shooting``: RK4 with 4 substeps per held-input segment,
  cost h u_k'Ru_k.

The plant's vector field is evaluated on CasADi ``SX`` symbols (it is written
with numpy functions, which dispatch to CasADi). IPOPT runs with CasADi's
exact Hessian of the Lagrangian (``hessian_approximation="exact"``) or, for the
measurement of what a Hessian is worth, with IPOPT's limited-memory BFGS.
Build (graph, derivatives, solver object) is timed apart from the solves.
"""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass

import numpy as np

from systems.trajopt.guess import resample_guess
from systems.trajopt.orthogonal import collocation_scheme
from systems.trajopt.problem import TrajectoryProblem

CASADI_METHODS = ("collocation", "collocation_midpoint", "legendre_D3", "radau_D3",
                  "multiple_shooting")
HESSIANS = ("exact", "limited-memory")
RK4_SUBSTEPS = 4


def casadi_version() -> str | None:
    """CasADi's version, or None when it cannot be imported (the benchmark then says so)."""
    try:
        import casadi
    except ImportError:
        return None
    return str(casadi.__version__)


@dataclass(frozen=True)
class CasadiRecord:
    """One (problem, method) solved by CasADi + IPOPT: medians over ``repeats`` solves."""

    method: str
    hessian: str
    status: str
    success: bool
    cost: float
    t_f: float
    iterations: int
    build_s: float
    solve_s: float
    solve_runs_s: tuple[float, ...]


class _Nlp:
    """Decision variables with bounds and guesses, constraints g(w) in [lbg, ubg], a cost."""

    def __init__(self, ca):
        self.ca = ca
        self.w, self.lbw, self.ubw, self.w0 = [], [], [], []
        self.g, self.lbg, self.ubg = [], [], []
        self.cost = 0

    def variable(self, name: str, guess, lower, upper):
        size = np.size(guess)
        v = self.ca.SX.sym(name, size)
        self.w.append(v)
        self.w0.extend(np.ravel(guess).tolist())
        self.lbw.extend(np.broadcast_to(lower, (size,)).tolist())
        self.ubw.extend(np.broadcast_to(upper, (size,)).tolist())
        return [v[i] for i in range(size)]

    def equal(self, expressions) -> None:
        self.constrain(expressions, 0.0, 0.0)

    def constrain(self, expressions, lower, upper) -> None:
        expressions = list(expressions)
        self.g.extend(expressions)
        self.lbg.extend(np.broadcast_to(lower, (len(expressions),)).tolist())
        self.ubg.extend(np.broadcast_to(upper, (len(expressions),)).tolist())


def _times(array, scalar) -> np.ndarray:
    """array * scalar elementwise (an SX scalar times a numpy array would be converted)."""
    return np.array([a * scalar for a in np.ravel(array)], dtype=object)


def _f(problem: TrajectoryProblem, x, u):
    return list(problem.plant.vector_field(np.array(x, dtype=object), np.array(u, dtype=object)))


def _endpoints_and_time(nlp: _Nlp, problem: TrajectoryProblem, t_f_guess: float):
    if problem.free_final_time:
        (t_f,) = nlp.variable("t_f", [t_f_guess], problem.t_f_lower, problem.t_f_upper)
        nlp.cost = nlp.cost + problem.time_weight * t_f
        return t_f
    return problem.final_time


def _state_variable(nlp: _Nlp, problem: TrajectoryProblem, name: str, guess, which: str = ""):
    box = {"start": problem.initial_set, "goal": problem.goal_set}.get(which, problem.state_box)
    return nlp.variable(name, guess, box.lower, box.upper)


def _input_variable(nlp: _Nlp, problem: TrajectoryProblem, name: str, guess, last: bool):
    box = problem.input_box
    lower, upper = box.lower, box.upper
    if last and problem.final_input is not None:
        lower = upper = problem.final_input
    return nlp.variable(name, guess, lower, upper)


def _hermite_simpson(nlp: _Nlp, problem: TrajectoryProblem, midpoint: bool):
    N = problem.num_segments
    fractions = np.linspace(0.0, 1.0, N + 1)
    t_guess, x_guess, u_guess = resample_guess(problem, None, fractions)
    _, _, u_mids = resample_guess(problem, None, (np.arange(N) + 0.5) / N)
    t_f = _endpoints_and_time(nlp, problem, t_guess)
    h = t_f / N
    which = {0: "start", N: "goal"}
    X = [_state_variable(nlp, problem, f"x{k}", x_guess[:, k], which.get(k, ""))
         for k in range(N + 1)]
    U = [_input_variable(nlp, problem, f"u{k}", u_guess[:, k], k == N) for k in range(N + 1)]
    F = [_f(problem, X[k], U[k]) for k in range(N + 1)]
    R = problem.input_weight
    for k in range(N):
        xa, xb, fa, fb = (np.array(v, dtype=object) for v in (X[k], X[k + 1], F[k], F[k + 1]))
        x_mid = 0.5 * (xa + xb) + _times(fa - fb, h / 8.0)
        ua, ub = np.array(U[k], dtype=object), np.array(U[k + 1], dtype=object)
        if midpoint:
            box = problem.input_box
            u_mid = np.array(nlp.variable(f"um{k}", u_mids[:, k], box.lower, box.upper),
                             dtype=object)
            nlp.cost = nlp.cost + (ua @ R @ ua + 4.0 * (u_mid @ R @ u_mid)
                                   + ub @ R @ ub) * (h / 6.0)
        else:
            u_mid = 0.5 * (ua + ub)
            nlp.cost = nlp.cost + (ua @ R @ ua + ua @ R @ ub + ub @ R @ ub) * (h / 3.0)
        slope = _times(xa - xb, -1.5 / h) - 0.25 * (fa + fb)
        nlp.equal(slope - np.array(_f(problem, x_mid, u_mid), dtype=object))
    return t_f


def _orthogonal(nlp: _Nlp, problem: TrajectoryProblem, points: str):
    N = problem.num_segments
    scheme = collocation_scheme(points, 3)
    D = scheme.degree
    fractions = ((np.arange(N)[:, None] + scheme.tau[None, :]) / N).reshape(-1)
    t_guess, x_guess, u_guess = resample_guess(problem, None, np.append(fractions, 1.0))
    t_f = _endpoints_and_time(nlp, problem, t_guess)
    h = t_f / N
    radau = points == "radau"
    R = problem.input_weight
    x_k = _state_variable(nlp, problem, "x0", x_guess[:, 0], "start")
    for k in range(N):
        column = k * (D + 1)
        u = np.array(_input_variable(nlp, problem, f"u{k}", np.mean(
            u_guess[:, column:column + D + 1], axis=1), k == N - 1), dtype=object)
        inner = [np.array(_state_variable(nlp, problem, f"x{k}_{i}", x_guess[:, column + i],
                                          "goal" if radau and k == N - 1 and i == D else ""),
                          dtype=object) for i in range(1, D + 1)]
        nodes = [np.array(x_k, dtype=object)] + inner
        stacked = np.array(nodes, dtype=object)
        for i in range(1, D + 1):
            f = np.array(_f(problem, nodes[i], u), dtype=object)
            nlp.equal(scheme.differentiation[i - 1] @ stacked - _times(f, h))
            nlp.cost = nlp.cost + (u @ R @ u) * (h * scheme.weights[i - 1])
        if radau:
            x_k = list(inner[-1])
        else:
            x_next = _state_variable(nlp, problem, f"x{k + 1}", x_guess[:, column + D + 1],
                                     "goal" if k == N - 1 else "")
            nlp.equal(scheme.continuity @ stacked - np.array(x_next, dtype=object))
            x_k = x_next
    return t_f


def _rk4(problem: TrajectoryProblem, x, u, h):
    x = np.array(x, dtype=object)
    step = h / RK4_SUBSTEPS
    for _ in range(RK4_SUBSTEPS):
        k1 = np.array(_f(problem, x, u), dtype=object)
        k2 = np.array(_f(problem, x + _times(k1, 0.5 * step), u), dtype=object)
        k3 = np.array(_f(problem, x + _times(k2, 0.5 * step), u), dtype=object)
        k4 = np.array(_f(problem, x + _times(k3, step), u), dtype=object)
        x = x + _times(k1 + 2.0 * k2 + 2.0 * k3 + k4, step / 6.0)
    return x


def _multiple_shooting(nlp: _Nlp, problem: TrajectoryProblem):
    N = problem.num_segments
    t_guess, x_guess, _ = resample_guess(problem, None, np.linspace(0.0, 1.0, N + 1))
    _, _, u_mid = resample_guess(problem, None, (np.arange(N) + 0.5) / N)
    t_f = _endpoints_and_time(nlp, problem, t_guess)
    h = t_f / N
    R = problem.input_weight
    which = {0: "start", N: "goal"}
    X = [_state_variable(nlp, problem, f"x{k}", x_guess[:, k], which.get(k, ""))
         for k in range(N + 1)]
    for k in range(N):
        u = np.array(_input_variable(nlp, problem, f"u{k}", u_mid[:, k], k == N - 1),
                     dtype=object)
        nlp.equal(np.array(X[k + 1], dtype=object) - _rk4(problem, X[k], u, h))
        nlp.cost = nlp.cost + (u @ R @ u) * h
    return t_f


def build_casadi(problem: TrajectoryProblem, method: str, hessian: str = "exact"):
    """(solver, arguments, t_f expression function) of one transcription; needs casadi."""
    import casadi as ca

    if method not in CASADI_METHODS:
        raise ValueError(f"method must be one of {CASADI_METHODS}, got {method!r}")
    ca.GlobalOptions.setNumpyMode(-1)  # numpy functions on SX: CasADi's own (silently)
    nlp = _Nlp(ca)
    # numpy's object-array loops report stale floating-point flags; they say nothing here
    with np.errstate(invalid="ignore"):
        if method.startswith("collocation"):
            t_f = _hermite_simpson(nlp, problem, method == "collocation_midpoint")
        elif method == "multiple_shooting":
            t_f = _multiple_shooting(nlp, problem)
        else:
            t_f = _orthogonal(nlp, problem, method.split("_")[0])
    w = ca.vertcat(*nlp.w)
    options = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
               "ipopt.hessian_approximation": hessian}
    solver = ca.nlpsol("solver", "ipopt", {"x": w, "f": nlp.cost, "g": ca.vertcat(*nlp.g)},
                       options)
    arguments = {"x0": nlp.w0, "lbx": nlp.lbw, "ubx": nlp.ubw, "lbg": nlp.lbg, "ubg": nlp.ubg}
    t_f_of = ca.Function("t_f", [w], [ca.SX(t_f) if not isinstance(t_f, ca.SX) else t_f])
    return solver, arguments, t_f_of


def benchmark_casadi(problem: TrajectoryProblem, method: str, repeats: int,
                     hessian: str = "exact") -> CasadiRecord:
    """Build once (timed), then ``repeats`` timed solves from the same straight-line guess."""
    start = time.perf_counter()
    solver, arguments, t_f_of = build_casadi(problem, method, hessian)
    build_s = time.perf_counter() - start
    runs = []
    solution = None
    for _ in range(repeats):
        start = time.perf_counter()
        solution = solver(**arguments)
        runs.append(time.perf_counter() - start)
    stats = solver.stats()
    return CasadiRecord(
        method=method, hessian=hessian, status=str(stats["return_status"]),
        success=bool(stats["success"]), cost=float(solution["f"]),
        t_f=float(t_f_of(solution["x"])), iterations=int(stats["iter_count"]),
        build_s=build_s, solve_s=statistics.median(runs), solve_runs_s=tuple(runs),
    )
