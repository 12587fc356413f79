r"""The MPC tracker's QP: built once on a MathematicalProgram, updated in place at every sample.

At the sample t_k with measured deviation δx_0 = x - x̄_k, over the horizon j = 0..H-1
(grid indices k + j, :class:`~systems.mpc.design.MpcDesign`):

.. math::

    \min\; \sum_{j=0}^{H-1} \delta u_j^T R\,dt\,\delta u_j
          + \sum_{j=1}^{H-1} \delta x_j^T Q\,dt\,\delta x_j
          + \delta x_H^T S(t_{k+H}) \delta x_H
          + \sum_{j=1}^{H} \rho_1 (\epsilon_j + \sigma_j) + \rho_2 (\epsilon_j^2 + \sigma_j^2)

subject to the dynamics δx_{j+1} = A^d δx_j + B^d δu_j + c (equalities), the input box
u_min <= ū_{k+j} + δu_j <= u_max (hard: bounds on δu), the state box relaxed by
ε_j >= 0 in half-widths w_i, x_min,i - w_i ε_j <= x̄_{k+j,i} + δx_{j,i} <= x_max,i + w_i ε_j,
(and |δx_{j,i}| <= d_i + w_i ε_j for a deviation bound d, a tube around the reference),
and the linearized path constraints relaxed by σ_j >= 0,
h_{k+j} + H^x δx_j + H^u δu_j + σ_j >= 0 (H^u dropped at j = H). The program's
bindings keep their sparsity; each sample rewrites the dynamics' coefficients, the
terminal cost, the bounds and the path rows (``UpdateCoefficients``, ``set_bounds``),
never the structure. With ``MpcOptions.warm_start`` OSQP starts from the previous solution
shifted by one sample (Drake 1.58 passes OSQP a primal start only, its duals start at zero);
Clarabel is given no start (Drake 1.58's ClarabelSolver ignores one).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram, OsqpSolver, SolverOptions

from systems.mpc.design import MpcDesign
from systems.validation import instance_of

RAW_INPUT_TOLERANCE = 1e-6
"""A solved input further than this outside the box (before the final clip) is logged."""


@dataclass(frozen=True)
class QpStep:
    """One sample's solve.

    Attributes
    ----------
    success : bool
        The solver reported success and the solution is finite.
    input : ndarray (m,)
        ū_k + δu_0 (not yet clipped), NaN if the solve failed.
    box_slack, path_slack : float
        max_j ε_j and max_j σ_j (0 without such constraints).
    iterations : int
    solve_s, solve_cpu_s : float
        Wall time and CPU time of this process for the update and the solve.
    solution : ndarray
        The whole decision vector z (the next warm start), NaN if the solve failed.
    status : str
    warm_started : bool
        The solver was given a start (OSQP with ``MpcOptions.warm_start`` and a finite one).
    """

    success: bool
    input: np.ndarray
    box_slack: float
    path_slack: float
    iterations: int
    solve_s: float
    solve_cpu_s: float
    solution: np.ndarray
    status: str
    warm_started: bool = False


class TrackingQp:
    """The QP of the module docstring for one design; ``solve(k, dx0, warm)`` per sample.

    Not thread-safe: the program is scratch space rewritten by every call.
    """

    def __init__(self, design: MpcDesign):
        instance_of(design, "TrackingQp design", MpcDesign)
        self.design = design
        d, o = design, design.options
        H, n, m, p = o.horizon, d.num_states, d.num_inputs, d.num_path
        self._H, self._n, self._m, self._p = H, n, m, p
        prog = MathematicalProgram()
        du = prog.NewContinuousVariables(H * m, "du")
        dx = prog.NewContinuousVariables(H * n, "dx")
        finite = np.isfinite(d.state_lower) | np.isfinite(d.state_upper) | \
            np.isfinite(d.deviation_bound)
        self._has_box = bool(np.any(finite))
        eps = prog.NewContinuousVariables(H if self._has_box else 0, "eps")
        sigma = prog.NewContinuousVariables(H if p else 0, "sigma")
        self.prog, self._du, self._dx, self._eps, self._sigma = prog, du, dx, eps, sigma
        self._running_cost(d)
        self._terminal = prog.AddQuadraticCost(np.eye(n), np.zeros(n), dx[-n:], is_convex=True)
        for slack in (eps, sigma):
            if slack.size:
                prog.AddQuadraticCost(2.0 * o.slack_quadratic_weight * np.eye(slack.size),
                                      o.slack_linear_weight * np.ones(slack.size), slack,
                                      is_convex=True)
                prog.AddBoundingBoxConstraint(0.0, np.inf, slack)
        self._dynamics_matrix = np.zeros((H * n, H * (m + n)))
        rows = np.arange(H * n)
        self._dynamics_matrix[rows, H * m + rows] = 1.0
        self._dynamics = prog.AddLinearEqualityConstraint(
            self._dynamics_matrix, np.zeros(H * n), np.concatenate([du, dx]))
        self._inputs = prog.AddBoundingBoxConstraint(np.zeros(H * m), np.zeros(H * m), du)
        self._box = self._box_rows(d) if self._has_box else None
        self._path_matrix = np.zeros((H * p, H * (m + n) + sigma.size))
        self._block_indices()
        self._path = (prog.AddLinearConstraint(self._path_matrix, np.zeros(H * p),
                                               np.full(H * p, np.inf),
                                               np.concatenate([du, dx, sigma]))
                      if p else None)
        self._solver, self._solver_options = _solver(o)
        self._warm = o.warm_start and o.solver == "osqp"

    @property
    def num_variables(self) -> int:
        return int(self.prog.num_vars())

    def _running_cost(self, d: MpcDesign) -> None:
        H, n, m, dt = self._H, self._n, self._m, d.sample_period
        tracker = d.tracker
        blocks = [np.kron(np.eye(H), tracker.R * dt)]
        if H > 1:
            blocks.append(np.kron(np.eye(H - 1), tracker.Q * dt))
        size = H * m + (H - 1) * n
        W = np.zeros((size, size))
        W[:H * m, :H * m] = blocks[0]
        if H > 1:
            W[H * m:, H * m:] = blocks[1]
        self.prog.AddQuadraticCost(2.0 * W, np.zeros(size),
                                   np.concatenate([self._du, self._dx[:(H - 1) * n]]),
                                   is_convex=True)

    def _box_rows(self, d: MpcDesign):
        """x̄ + δx_j + w ε_j >= x_min and x̄ + δx_j - w ε_j <= x_max, j = 1..H (and
        |δx_j| <= d relaxed alike); w is d where finite, else the box's half-width, else 1."""
        H, n = self._H, self._n
        width = 0.5 * (d.state_upper - d.state_lower)
        width = np.where(np.isfinite(width) & (width > 0), width, 1.0)
        width = np.where(np.isfinite(d.deviation_bound), d.deviation_bound, width)
        column = np.kron(np.eye(H), width.reshape(n, 1))
        variables = np.concatenate([self._dx, self._eps])
        lower = self.prog.AddLinearConstraint(np.hstack([np.eye(H * n), column]),
                                              np.zeros(H * n), np.full(H * n, np.inf), variables)
        upper = self.prog.AddLinearConstraint(np.hstack([np.eye(H * n), -column]),
                                              np.full(H * n, -np.inf), np.zeros(H * n), variables)
        return lower, upper

    def update(self, k: int, dx0: np.ndarray) -> None:
        """Rewrite the program for the sample at grid index k with deviation δx_0 = dx0."""
        d, H, n = self.design, self._H, self._n
        window = d.window(k)
        steps, ahead = window[:-1], window[1:]
        M = self._dynamics_matrix
        M[self._b_rows, self._b_cols] = -d.Bd[steps]
        if H > 1:
            M[self._a_rows, self._a_cols] = -d.Ad[steps[1:]]
        rhs = d.c[steps].reshape(-1).copy()
        rhs[:n] += d.Ad[steps[0]] @ dx0
        self._dynamics.evaluator().UpdateCoefficients(M, rhs)
        self._terminal.evaluator().UpdateCoefficients(2.0 * d.S[ahead[-1]], np.zeros(n))
        u_ref = d.u_ref[steps].reshape(-1)
        self._inputs.evaluator().set_bounds(np.tile(d.input_lower, H) - u_ref,
                                            np.tile(d.input_upper, H) - u_ref)
        if self._box is not None:
            x_ref = d.x_ref[ahead].reshape(-1)
            deviation = np.tile(d.deviation_bound, H)
            self._box[0].evaluator().set_bounds(
                np.maximum(np.tile(d.state_lower, H) - x_ref, -deviation), np.full(H * n, np.inf))
            self._box[1].evaluator().set_bounds(
                np.full(H * n, -np.inf), np.minimum(np.tile(d.state_upper, H) - x_ref, deviation))
        if self._path is not None:
            P = self._path_matrix
            P[self._hx_rows, self._hx_cols] = d.path_state_jacobian[ahead]
            if H > 1:
                P[self._hu_rows, self._hu_cols] = d.path_input_jacobian[ahead[:-1]]
            self._path.evaluator().UpdateCoefficients(
                P, -d.path_value[ahead].reshape(-1), np.full(H * self._p, np.inf))

    def _block_indices(self) -> None:
        """Where each step's blocks sit: B^d_j and A^d_j (j >= 1) in the dynamics rows,
        H^x (step j + 1) and H^u (step j + 1 < H) in the path rows; sigma's 1s set once."""
        H, n, m, p = self._H, self._n, self._m, self._p
        j = np.arange(H)[:, None, None]
        r, cn, cm = np.arange(n)[None, :, None], np.arange(n)[None, None, :], \
            np.arange(m)[None, None, :]
        self._b_rows, self._b_cols = np.broadcast_arrays(j * n + r, j * m + cm)
        j1 = j[1:]
        self._a_rows, self._a_cols = np.broadcast_arrays(j1 * n + r, H * m + (j1 - 1) * n + cn)
        rp = np.arange(p)[None, :, None]
        self._hx_rows, self._hx_cols = np.broadcast_arrays(j * p + rp, H * m + j * n + cn)
        self._hu_rows, self._hu_cols = np.broadcast_arrays(j[:-1] * p + rp,
                                                           (j[:-1] + 1) * m + cm)
        if p:
            self._path_matrix[np.arange(H * p), H * (m + n) + np.repeat(np.arange(H), p)] = 1.0

    def solve(self, k: int, dx0, warm_start=None) -> QpStep:
        """Update for (k, δx_0), solve, report. ``warm_start`` (a previous z, shifted) is the
        solver's start when the options ask for one and the solver is OSQP; else unused."""
        start, cpu = time.perf_counter(), time.process_time()
        dx0 = np.asarray(dx0, dtype=float).reshape(-1)
        self.update(k, dx0)
        guess = None
        if self._warm and warm_start is not None and np.all(np.isfinite(warm_start)):
            guess = np.asarray(warm_start, dtype=float)
        result = self._solver.Solve(self.prog, guess, self._solver_options)
        z = result.GetSolution()
        elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu
        iterations = _iterations(result)
        success = bool(result.is_success()) and bool(np.all(np.isfinite(z)))
        status = result.get_solution_result().name
        if not success:
            nan = np.full(self._m, np.nan)
            return QpStep(False, nan, np.nan, np.nan, iterations, elapsed, cpu,
                          np.full(z.size, np.nan), status, guess is not None)
        u = self.design.u_ref[self.design.window(k)[0]] + z[:self._m]
        first = self._H * (self._m + self._n)
        eps, sigma = z[first:first + self._eps.size], z[first + self._eps.size:]
        return QpStep(True, u, _largest(eps), _largest(sigma), iterations, elapsed, cpu, z,
                      status, guess is not None)

    def shifted(self, z: np.ndarray) -> np.ndarray:
        """The warm start of the next sample: z shifted by one step, its last step repeated."""
        out = np.array(z, dtype=float)
        H, n, m = self._H, self._n, self._m
        blocks = [(0, m), (H * m, n)]
        offset = H * (m + n)
        for size in (self._eps.size, self._sigma.size):
            if size:
                blocks.append((offset, 1))
                offset += size
        for first, width in blocks:
            part = out[first:first + H * width].reshape(H, width)
            part[:-1] = part[1:].copy()
        return out


def _largest(slack: np.ndarray) -> float:
    return float(max(0.0, np.max(slack))) if slack.size else 0.0


def _iterations(result) -> int:
    details = result.get_solver_details()
    for name in ("iter", "iterations"):
        if hasattr(details, name):
            return int(getattr(details, name))
    return -1


def _solver(options):
    """The solver and its options: tolerances and the iteration limit."""
    settings = SolverOptions()
    if options.solver == "osqp":
        solver = OsqpSolver()
        values = {"eps_abs": options.tolerance, "eps_rel": options.tolerance,
                  "max_iter": options.max_iterations, "polishing": 1}
    else:
        solver = ClarabelSolver()
        values = {"tol_gap_abs": options.tolerance, "tol_gap_rel": options.tolerance,
                  "tol_feas": options.tolerance, "max_iter": options.max_iterations}
    for name, value in values.items():
        settings.SetOption(solver.solver_id(), name, value)
    return solver, settings
