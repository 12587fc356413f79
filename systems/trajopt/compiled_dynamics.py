r"""f, its Jacobian and the RK4 flow with its sensitivities, compiled by numba from the plant.

The text :mod:`systems.trajopt.codegen` writes for a plant (one statement per
distinct subexpression of f and of [A B]) runs on scalars as well as on arrays
of K points. This module puts it in a generated module, as the point function of
two numba kernels:

- ``batch(X, U, F, J)``: F[:, k] = f(x_k, u_k) and J[k] = [A_k B_k] for the K
  columns of X (n, K) and U (m, K), the evaluation behind
  :class:`~systems.trajopt.dynamics.DynamicsDerivatives`;
- ``rk4(X, U, step, substeps, free_time, ds, states, sensitivities)``: the RK4
  flow of :mod:`systems.trajopt.rk4_sensitivity` and its forward sensitivities
  for every shooting segment,

  .. math::

      \partial k_i = A_i\,\partial z_i + B_i\,\partial u,\qquad
      Z^+ = Z + \tfrac s6 (\partial k_1 + 2\partial k_2 + 2\partial k_3 + \partial k_4)
            + \tfrac16 (k_1 + 2k_2 + 2k_3 + k_4)\,\partial s,

  with the segment's parameters (x_k, u_k[, t_f]) as the columns of Z and
  :math:`\partial s / \partial t_f` = ``ds``.

Why compiled: the numpy form costs one numpy call (with its fixed overhead) per
subexpression and per batched product whatever the number of points, so an RK4
evaluation costs about stages x operations calls; the kernel runs the same
recursion as one call of machine code, and where multiple shooting spends its
solve time is measured in studies.bench.trajopt. The module is written once per
plant text into the kernel directory (:mod:`systems.jit_modules`); numba caches
the machine code beside it, so the compile is paid once per plant and machine.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from systems.jit_modules import load_module, text_key

_log = logging.getLogger(__name__)

MODULE_FORMAT = 1
"""Bumped when a kernel's calling convention changes (part of every module's key)."""

_KERNELS = '''

@njit(cache=True, error_model="numpy")
def batch(X, U, F, J):
    x = np.empty(__N__)
    u = np.empty(__M__)
    f = np.empty(__N__)
    jac = np.zeros((__N__, __N__ + __M__))  # the point function writes its nonzeros only
    for k in range(X.shape[1]):
        for i in range(__N__):
            x[i] = X[i, k]
        for j in range(__M__):
            u[j] = U[j, k]
        point(x, u, f, jac)
        for i in range(__N__):
            F[i, k] = f[i]
            for c in range(__N__ + __M__):
                J[k, i, c] = jac[i, c]


@njit(cache=True, error_model="numpy")
def rk4(X, U, step, substeps, free_time, ds, states, sensitivities):
    d = sensitivities.shape[3]
    z = np.empty(__N__)
    zs = np.empty(__N__)
    u = np.empty(__M__)
    Z = np.empty((__N__, d))
    Zs = np.empty((__N__, d))
    f = np.empty(__N__)
    jac = np.zeros((__N__, __N__ + __M__))
    K = np.empty((4, __N__))
    DK = np.empty((4, __N__, d))
    for k in range(X.shape[0]):
        s = step[k]
        for i in range(__N__):
            z[i] = X[k, i]
            for c in range(d):
                Z[i, c] = 1.0 if c == i else 0.0
        for j in range(__M__):
            u[j] = U[k, j]
        states[0, k] = z
        sensitivities[0, k] = Z
        for sub in range(substeps):
            for stage in range(4):
                a = 0.0 if stage == 0 else (0.5 if stage < 3 else 1.0)
                for i in range(__N__):
                    previous = K[stage - 1, i] if stage > 0 else 0.0
                    zs[i] = z[i] + a * s * previous
                    for c in range(d):
                        slope = DK[stage - 1, i, c] if stage > 0 else 0.0
                        Zs[i, c] = Z[i, c] + a * s * slope
                    if free_time:
                        Zs[i, d - 1] += a * previous * ds
                point(zs, u, f, jac)
                for i in range(__N__):
                    K[stage, i] = f[i]
                    for c in range(d):
                        total = 0.0
                        for l in range(__N__):
                            total += jac[i, l] * Zs[l, c]
                        DK[stage, i, c] = total
                    for j in range(__M__):
                        DK[stage, i, __N__ + j] += jac[i, __N__ + j]
            for i in range(__N__):
                slope = (K[0, i] + 2.0 * K[1, i] + 2.0 * K[2, i] + K[3, i]) / 6.0
                for c in range(d):
                    Z[i, c] += s * (DK[0, i, c] + 2.0 * DK[1, i, c] + 2.0 * DK[2, i, c]
                                    + DK[3, i, c]) / 6.0
                if free_time:
                    Z[i, d - 1] += slope * ds
                z[i] += s * slope
            states[sub + 1, k] = z
            sensitivities[sub + 1, k] = Z
'''


def module_source(generated: str, n: int, m: int, plant_name: str) -> str:
    """The module text: the generated ``evaluate`` as the inlined point function, and the
    kernels of the module docstring specialized to n states and m inputs."""
    if not generated.startswith("def evaluate(X, U, F, J):"):
        raise ValueError("compiled_dynamics: the generated text does not define evaluate")
    point = generated.replace("def evaluate(X, U, F, J):", "def point(X, U, F, J):", 1)
    header = (f"# Generated by systems.trajopt.compiled_dynamics (format {MODULE_FORMAT}) for "
              f"the plant {plant_name!r}; do not edit.\n"
              "import numpy as np\nfrom numba import njit\n\n\n"
              '@njit(cache=True, inline="always", error_model="numpy")\n')
    kernels = _KERNELS.replace("__N__", str(int(n))).replace("__M__", str(int(m)))
    return header + point + kernels


class CompiledDynamics:
    """The kernels of the module docstring for one plant's generated text.

    Parameters
    ----------
    generated : str
        ``codegen.generate_source``'s text of ``evaluate(X, U, F, J)``.
    n, m : int
        States and inputs.
    plant_name : str
        Written into the module's header (the key is the text's hash).

    Construction loads the module and runs both kernels once, so a compile
    error surfaces here and the compile time is spent (and recorded in
    ``compile_seconds``) while the program is built, not inside a solve.
    """

    def __init__(self, generated: str, n: int, m: int, plant_name: str):
        self.n, self.m = int(n), int(m)
        self.source = module_source(generated, n, m, plant_name)
        self.key = text_key(self.source)
        start = time.perf_counter()
        self.module = load_module("trajopt_dynamics", self.key, self.source)
        self.evaluate(np.zeros((self.n, 1)), np.zeros((self.m, 1)))
        self.rk4(np.zeros((1, self.n)), np.zeros((1, self.m)), np.ones(1), 1, True, 1.0)
        self.rk4(np.zeros((1, self.n)), np.zeros((1, self.m)), np.ones(1), 1, False, 0.0)
        self.compile_seconds = time.perf_counter() - start
        _log.debug("trajopt dynamics %s for %s ready in %.2f s", self.key, plant_name,
                   self.compile_seconds)

    def evaluate(self, X: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """F (n, K) and J (K, n, n + m) at the columns of X (n, K), U (m, K)."""
        X = np.ascontiguousarray(X, dtype=float)
        U = np.ascontiguousarray(U, dtype=float).reshape(self.m, X.shape[1])
        K = X.shape[1]
        F, J = np.empty((self.n, K)), np.empty((K, self.n, self.n + self.m))
        self.module.batch(X, U, F, J)
        return F, J

    def rk4(self, X: np.ndarray, U: np.ndarray, step: np.ndarray, substeps: int,
            free_time: bool, ds: float) -> tuple[np.ndarray, np.ndarray]:
        """States (S + 1, N, n) and sensitivities (S + 1, N, n, d) of N segments from X (N, n)
        under held U (N, m) with RK4 steps ``step`` (N,); d = n + m (+ 1 when ``free_time``,
        whose column moves with the step at rate ``ds``)."""
        X = np.ascontiguousarray(X, dtype=float)
        N = X.shape[0]
        U = np.ascontiguousarray(U, dtype=float).reshape(N, self.m)
        step = np.ascontiguousarray(np.broadcast_to(step, (N,)), dtype=float)
        d = self.n + self.m + int(free_time)
        states = np.empty((substeps + 1, N, self.n))
        sensitivities = np.empty((substeps + 1, N, self.n, d))
        self.module.rk4(X, U, step, int(substeps), bool(free_time), float(ds), states,
                        sensitivities)
        return states, sensitivities
