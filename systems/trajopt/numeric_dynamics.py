r"""f, its Jacobian and the RK4 flow with its sensitivities for a numeric-route plant.

A plant on the numeric route (``Plant.route == "numeric"``: a MultibodyPlant evaluated by
Drake) has no Expressions to generate code from. :class:`NumericDynamics` gives the
transcriptions the same two calls as the compiled kernels of
:mod:`systems.trajopt.compiled_dynamics`:

- ``evaluate(X, U)``: F (n, K) and J = [A B] (K, n, n + m) at K points, from the plant's
  ``numeric_field.derivatives`` (Drake's AutoDiffXd seeded with the n + m directions);
- ``rk4(X, U, step, substeps, free_time, ds)``: the RK4 flow of N segments and its forward
  sensitivities,

  .. math::

      \partial k_i = A_i\,\partial z_i + B_i\,\partial u,\qquad
      Z^+ = Z + \tfrac s6 (\partial k_1 + 2\partial k_2 + 2\partial k_3 + \partial k_4)
            + \tfrac16 (k_1 + 2k_2 + 2k_3 + k_4)\,\partial s,

  each stage one ``evaluate`` over all N segments.

Drake's AutoDiffXd evaluation is the cost of every numeric solve, and a transcription asks
for the same points several times per NLP evaluation (shooting defects, path points and the
running cost each replay the same RK4 flow), so ``evaluate`` keeps the last
:data:`CACHE_SIZE` results keyed by the exact bytes of (X, U).
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from systems.plants.plant import Plant

CACHE_SIZE = 256
"""Evaluations of (X, U) kept (the stages of a few RK4 flows)."""


class NumericDynamics:
    """The ``evaluate`` / ``rk4`` pair of the module docstring for one numeric-route plant."""

    def __init__(self, plant: Plant):
        self.field = plant.numeric_field
        self.n, self.m = plant.n, plant.m
        self._cache: OrderedDict = OrderedDict()

    def evaluate(self, X: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """F (n, K) and J (K, n, n + m) at the columns of X (n, K), U (m, K) (copies)."""
        X = np.ascontiguousarray(X, dtype=float)
        U = np.ascontiguousarray(U, dtype=float).reshape(self.m, X.shape[1])
        key = (X.shape, X.tobytes(), U.tobytes())
        found = self._cache.get(key)
        if found is None:
            found = self.field.derivatives(X, U)
            self._cache[key] = found
            if len(self._cache) > CACHE_SIZE:
                self._cache.popitem(last=False)
        else:
            self._cache.move_to_end(key)
        return found[0].copy(), found[1].copy()

    def rk4(self, X: np.ndarray, U: np.ndarray, step: np.ndarray, substeps: int,
            free_time: bool, ds: float) -> tuple[np.ndarray, np.ndarray]:
        """States (S + 1, N, n) and sensitivities (S + 1, N, n, d) of N segments from X (N, n)
        under held U (N, m), RK4 steps ``step`` (N,); d = n + m (+ 1 when ``free_time``,
        whose column moves the step at rate ``ds``)."""
        n, m = self.n, self.m
        X = np.asarray(X, dtype=float)
        N = X.shape[0]
        U = np.asarray(U, dtype=float).reshape(N, m)
        d = n + m + int(free_time)
        s = np.broadcast_to(np.asarray(step, dtype=float), (N,))[:, None]
        dstep = np.zeros(d)
        if free_time:
            dstep[-1] = ds
        du = np.zeros((m, d))
        du[:, n:n + m] = np.eye(m)
        z, Z = X.copy(), np.zeros((N, n, d))
        Z[:, :, :n] = np.eye(n)
        states, sensitivities = [z], [Z]

        def stage(z, Z):
            F, J = self.evaluate(z.T, U.T)
            return F.T, J[:, :, :n] @ Z + J[:, :, n:] @ du

        for _ in range(int(substeps)):
            k1, d1 = stage(z, Z)
            k2, d2 = stage(z + 0.5 * s * k1, Z + 0.5 * s[:, :, None] * d1
                           + 0.5 * k1[:, :, None] * dstep)
            k3, d3 = stage(z + 0.5 * s * k2, Z + 0.5 * s[:, :, None] * d2
                           + 0.5 * k2[:, :, None] * dstep)
            k4, d4 = stage(z + s * k3, Z + s[:, :, None] * d3 + k3[:, :, None] * dstep)
            slope = (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0
            Z = Z + s[:, :, None] * (d1 + 2.0 * d2 + 2.0 * d3 + d4) / 6.0 \
                + slope[:, :, None] * dstep
            z = z + s * slope
            states.append(z)
            sensitivities.append(Z)
        return np.array(states), np.array(sensitivities)
