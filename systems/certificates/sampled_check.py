"""The sampled side of a certificate: V' of the true saturated loop at many points.

Independent of the SOS program (no Taylor polynomial, no remainder bound): the plant's
own vector field f(x, sat(u_c - K (x - x_c))) evaluated in batch, and

.. math::

    \\text{rate}(x) = \\frac{(x - x_c)^T \\dot S (x - x_c)
        + 2 (x - x_c)^T S (f(x, u(x)) - \\dot x_c)}{(x - x_c)^T S (x - x_c)}.

Its largest value over samples inside a certified sublevel set must be negative (the
sampled margin); a non-negative one contradicts the certificate.
"""

from __future__ import annotations

import numpy as np

from systems.certificates.law_pieces import LocalLoop
from systems.plants.plant import Plant


def ellipsoid_points(rng: np.random.Generator, S: np.ndarray, rho: float, count: int,
                     boundary: bool) -> np.ndarray:
    """``count`` offsets uniform in {d' S d <= rho} (or on its boundary), shape (count, n)."""
    n = S.shape[0]
    directions = rng.standard_normal((count, n))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    radii = np.ones(count) if boundary else rng.random(count) ** (1.0 / n)
    L = np.linalg.cholesky(S)  # S = L L'; d = sqrt(rho) L^-T y with |y| <= 1
    return np.sqrt(rho) * np.linalg.solve(L.T, (directions * radii[:, None]).T).T


def lyapunov_rate(plant: Plant, loop: LocalLoop, lower, upper, offsets: np.ndarray,
                  rho_dot: float = 0.0) -> np.ndarray:
    """V' / V (minus rho'/V on a moving boundary) at x_c + offsets, the law saturated."""
    X = loop.x_c[None, :] + offsets
    U = np.clip(loop.u_c[None, :] - offsets @ loop.K.T, lower, upper)
    F = plant.f_batch(X, U) - loop.xdot_c[None, :]
    V = np.einsum("ki,ij,kj->k", offsets, loop.S, offsets)
    V_dot = (np.einsum("ki,ij,kj->k", offsets, loop.S_dot, offsets)
             + 2.0 * np.einsum("ki,ij,kj->k", offsets, loop.S, F))
    return (V_dot - rho_dot) / V


def sampled_level_bound(plant: Plant, loop: LocalLoop, lower, upper, rng: np.random.Generator,
                        reference_level: float, directions: int = 1000) -> float:
    """The smallest level rho on sampled rays where V' >= 0 (an upper bound of any
    certified level); inf if no sampled point up to 1e6 reference levels has V' >= 0."""
    levels = reference_level * np.logspace(-6, 6, 121)
    unit = ellipsoid_points(rng, loop.S, 1.0, directions, boundary=True)
    for level in levels:
        if np.any(lyapunov_rate(plant, loop, lower, upper, np.sqrt(level) * unit) >= 0):
            return float(level)
    return np.inf
