r"""A constraint g(z) with a Jacobian of fixed sparsity, evaluated by numpy for all knots at once.

The transcriptions state their dynamics defects segment by segment: g_k is a
function of segment k's own variables, computed for many segments at once
together with its Jacobian block, whose structure (which entries may be
nonzero) is fixed. Drake calls a Python constraint with AutoDiffXd arguments;
:class:`SegmentConstraint` binds the segments in chunks and converts once per
call:

- the gradient of the arguments is the identity whenever a solver evaluates
  (SNOPT and IPOPT seed it so); that case is recognised and the chain-rule
  product with it skipped (a dense (rows x variables) @ (variables x
  variables) product, O(rows variables^2) work where the conversion itself is
  O(rows variables + variables^2));
- the sparsity pattern is declared, so SNOPT stores only those entries.

A Ctrl-C during a solve arrives as KeyboardInterrupt inside this callback
(Python runs signal handlers between bytecodes); SNOPT's wrapper reports it
as RuntimeError, which :func:`systems.trajopt.transcription.solve_program` turns
back into KeyboardInterrupt.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.solvers import MathematicalProgram

SparseEvaluate = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
"""z -> (g(z), Jacobian values at the (rows, columns) pairs, in their order)."""


CONVERSION_S_PER_ENTRY = 25e-9
"""Cost model of :func:`chunk_count`, seconds: Drake's AutoDiffXd round trip per (row x
variable) and (variable x variable) entry of one binding (extracting values and the seed,
building the result). Set from a measurement in studies.bench.trajopt; only the ratio to
:data:`CALL_S` matters."""

CALL_S = 40e-6
"""Cost model of :func:`chunk_count`, seconds: one vectorized numpy evaluation of the plant's
generated f, A, B (or of a comparable block of array operations), whatever the number of
points. Set from a measurement in studies.bench.trajopt."""


def chunk_count(rows: int, variables: int, num_segments: int, calls_per_evaluation: int) -> int:
    """How many bindings to split a segment constraint into: C minimizing
    C t_eval + (rows variables + variables^2) t_entry / C, i.e.
    C = sqrt((rows variables + variables^2) t_entry / t_eval), 1 <= C <= N."""
    t_eval = CALL_S * max(calls_per_evaluation, 1)
    best = np.sqrt((rows * variables + variables**2) * CONVERSION_S_PER_ENTRY / t_eval)
    return int(np.clip(round(best), 1, num_segments))

SegmentEvaluate = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
"""values (S, d) of the local variables of S segments -> (g (S, r), Jacobian blocks (S, r, d))."""


class EvaluationClock:
    """Calls of, and wall time spent in, the transcriptions' Python callbacks (profiling).

    One per process (:data:`CLOCK`); ``solve_program`` reads it around each solve, so a
    Reference reports how much of its solve time went into evaluating the constraints,
    costs and their derivatives (the rest is the NLP solver and Drake).
    """

    def __init__(self):
        self.calls, self.seconds = 0, 0.0
        self.deadline = float("inf")

    def read(self) -> tuple[int, float]:
        return self.calls, self.seconds

    def tick(self, start: float) -> None:
        """Count one call that began at ``start``; past the deadline, stop the solve."""
        now = time.perf_counter()
        self.calls += 1
        self.seconds += now - start
        if now > self.deadline:
            raise TimeLimitReached("trajectory optimization reached SolverOptions.time_limit_s")


class TimeLimitReached(RuntimeError):
    """Raised from a callback once the solve's wall-clock budget is spent."""


CLOCK = EvaluationClock()


def _autodiff_call(z: np.ndarray, evaluate, size: int, rows, columns, eye) -> np.ndarray:
    """Drake's float / AutoDiffXd calling convention around a (g, Jacobian values) function."""
    start = time.perf_counter()
    try:
        if z.dtype != object:
            return evaluate(np.asarray(z, dtype=float))[0]
        g, values = evaluate(ExtractValue(z).reshape(-1))
        dense = np.zeros((size, eye.shape[0]))
        dense[rows, columns] = values
        seed = ExtractGradient(z)
        if seed.shape != eye.shape or not np.array_equal(seed, eye):
            dense = dense @ seed
        return InitializeAutoDiff(g, dense).reshape(-1)
    finally:
        CLOCK.tick(start)


class _Chunk:
    """Segments [first, last) of a SegmentConstraint, bound to the variables they touch."""

    def __init__(self, owner: SegmentConstraint, first: int, last: int):
        self.owner, self.first, self.last = owner, first, last
        global_columns = owner.columns[first:last]
        self.variables = np.unique(global_columns)
        self.local = np.searchsorted(self.variables, global_columns)  # (S, d)
        S = last - first
        r_, c_ = owner.entries
        r = owner.mask.shape[0]
        self.size = S * r
        self.rows = (np.arange(S)[:, None] * r + r_[None, :]).reshape(-1)
        self.columns = self.local[:, c_].reshape(-1)
        self._eye = np.eye(self.variables.size)

    def evaluate(self, z: np.ndarray):
        g, blocks = self.owner.evaluate(z[self.local])
        r_, c_ = self.owner.entries
        return g.reshape(-1), blocks[:, r_, c_].reshape(-1)

    def __call__(self, z: np.ndarray) -> np.ndarray:
        self.owner.evaluations += 1
        return _autodiff_call(z, self.evaluate, self.size, self.rows, self.columns, self._eye)


class SegmentConstraint:
    """g_k(z_k) = 0 (or in bounds) for segments k = 0..N-1, each a function of its own local
    variables z_k = z[columns[k]] with a Jacobian block of structure ``mask`` (r, d).

    ``evaluate`` computes any number of segments at once (vectorized). The
    segments are bound in :func:`chunk_count` chunks: Drake's AutoDiffXd round
    trip costs O(rows x variables + variables^2) per binding (quadratic in the
    variables of one binding, so one binding over all segments is the slowest
    choice), while each binding costs one vectorized evaluation
    (``calls_per_evaluation`` evaluations of f: 3 for Hermite-Simpson, 1 for
    orthogonal collocation, 4 per RK4 substep for shooting).
    Calls are counted in ``evaluations`` (profiling).
    """

    def __init__(self, columns: np.ndarray, mask: np.ndarray, evaluate: SegmentEvaluate,
                 calls_per_evaluation: int = 1, chunks: int | None = None):
        self.columns = np.asarray(columns, dtype=np.intp)
        self.mask = np.asarray(mask, dtype=bool)
        if self.columns.ndim != 2 or self.mask.shape[1] != self.columns.shape[1]:
            raise ValueError("SegmentConstraint: columns (N, d) and mask (r, d) disagree")
        self.entries = np.nonzero(self.mask)
        self.evaluate = evaluate
        self.evaluations = 0
        N, d = self.columns.shape
        if chunks is None:
            chunks = chunk_count(N * self.mask.shape[0], np.unique(self.columns).size, N,
                                 calls_per_evaluation)
        bounds = np.linspace(0, N, int(chunks) + 1).round().astype(int)
        self.chunks = [_Chunk(self, a, b) for a, b in zip(bounds[:-1], bounds[1:], strict=True)
                       if b > a]

    def add_to(self, prog: MathematicalProgram, variables: np.ndarray, lower, upper,
               description: str) -> list:
        """Bind every chunk to its slice of ``variables`` (the global layout); the bindings.

        ``lower`` and ``upper`` are scalars or (r,) bounds of one segment's rows.
        """
        bindings = []
        r = self.mask.shape[0]
        lower = np.broadcast_to(np.asarray(lower, dtype=float), (r,))
        upper = np.broadcast_to(np.asarray(upper, dtype=float), (r,))
        for chunk in self.chunks:
            lo = np.tile(lower, chunk.last - chunk.first)
            hi = np.tile(upper, chunk.last - chunk.first)
            binding = prog.AddConstraint(
                chunk, lo, hi, np.asarray(variables)[chunk.variables],
                description=f"{description} [{chunk.first}..{chunk.last - 1}]")
            binding.evaluator().SetGradientSparsityPattern(
                list(zip(chunk.rows.tolist(), chunk.columns.tolist(), strict=True)))
            bindings.append(binding)
        assert sum(c.size for c in self.chunks) == r * self.columns.shape[0]
        return bindings

    def jacobian(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(g(z), dense Jacobian over all of z) in floats, for tests."""
        z = np.asarray(z, dtype=float)
        g, blocks = self.evaluate(z[self.columns])
        N, r = self.columns.shape[0], self.mask.shape[0]
        dense = np.zeros((N * r, z.size))
        r_, c_ = self.entries
        rows = (np.arange(N)[:, None] * r + r_[None, :]).reshape(-1)
        dense[rows, self.columns[:, c_].reshape(-1)] = blocks[:, r_, c_].reshape(-1)
        return g.reshape(-1), dense


class GradientCost:
    """A scalar cost c(z) computed with its gradient, for ``MathematicalProgram.AddCost``."""

    def __init__(self, num_vars: int, evaluate: Callable[[np.ndarray], tuple[float, np.ndarray]]):
        self.num_vars = int(num_vars)
        self.evaluate = evaluate
        self._eye = np.eye(self.num_vars)

    def __call__(self, z: np.ndarray):
        start = time.perf_counter()
        try:
            if z.dtype != object:
                return float(self.evaluate(np.asarray(z, dtype=float))[0])
            value, gradient = self.evaluate(ExtractValue(z).reshape(-1))
            gradient = np.asarray(gradient, dtype=float).reshape(1, -1)
            seed = ExtractGradient(z)
            if seed.shape != self._eye.shape or not np.array_equal(seed, self._eye):
                gradient = gradient @ seed
            return InitializeAutoDiff(np.array([value]), gradient)[0, 0]
        finally:
            CLOCK.tick(start)



def add_input_cost(prog: MathematicalProgram, inputs: np.ndarray, t_f_var, num_segments: int,
                   weight: np.ndarray, final_time: float) -> None:
    """(t_f / N) U'WU over the stacked inputs U: a convex quadratic cost for a fixed t_f,
    else a :class:`GradientCost` of (U, t_f).

    W is kron(I_N, R) for inputs held over each segment (multiple shooting, and
    orthogonal collocation's quadrature of its held input: the weights sum to 1),
    or Simpson's weights of the first-order hold (Hermite-Simpson collocation).
    """
    N = int(num_segments)
    U = np.asarray(inputs).reshape(-1)
    if t_f_var is None:
        h = final_time / N
        prog.AddQuadraticCost(2.0 * h * weight, np.zeros(U.size), U, is_convex=True
                              ).evaluator().set_description("running cost")
        return

    def evaluate(z: np.ndarray):
        u, t_f = z[:-1], z[-1]
        quadratic = float(u @ weight @ u)
        return t_f / N * quadratic, np.append(2.0 * t_f / N * (weight @ u), quadratic / N)

    prog.AddCost(GradientCost(U.size + 1, evaluate), np.append(U, t_f_var),
                 description="running cost")
