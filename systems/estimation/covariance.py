"""The filter covariance equations, integrated on the tracker's linearization (no Drake systems).

Along the reference, with A(t) = df/dx (x_ref(t), u_ref(t)) (the Jacobian Drake's
finite-horizon LQR linearizes with):

- continuous measurement (Kalman-Bucy), forward from P(t0) = P0:

  .. math::

      \\dot P = A P + P A^T + W - P C^T V^{-1} C P, \\qquad L(t) = P C^T V^{-1};

- sampled measurement every T_s (continuous-discrete Kalman filter): at each
  sample t_k the update (Joseph form)

  .. math::

      M_k = P^-_k C^T (C P^-_k C^T + V)^{-1}, \\quad
      P^+_k = (I - M_k C) P^-_k (I - M_k C)^T + M_k V M_k^T,

  and between samples the prediction P' = A P + P A^T + W from P^+_k to P^-_{k+1}
  (classical RK4 on :data:`SUBSTEPS_PER_SAMPLE` substeps).

Both integrate with classical RK4 on a fixed grid of A(t) (:class:`JacobianGrid`, step h,
A sampled at every half step), so that each Jacobian is evaluated once.

After t_f the gain is fixed (the steady-state gain at the goal) and the covariance of the
estimation error under that fixed gain is propagated on the goal linearization A_f:
P' = (A_f - L C) P + P (A_f - L C)^T + W + L V L^T (continuous, in closed form:
P(t) = P_s + e^{F s} (P(t_f) - P_s) e^{F^T s}, s = t - t_f, F = A_f - L C, P_s the
Lyapunov solution), the same update and prediction with M_inf, A_f (sampled, exactly:
e^{A_f h} and the Van Loan integral of W).
These are the predicted covariances the estimation-error band and the NEES use.
"""

from __future__ import annotations

import numpy as np

SUBSTEPS_PER_SAMPLE = 8
"""RK4 substeps of the covariance prediction between two samples."""

POST_POINTS = 200
"""Points of the stored covariance on the horizon after t_f (continuous measurement)."""

_TAYLOR_TERMS = 18


def symmetric(P: np.ndarray) -> np.ndarray:
    """(P + P^T) / 2 over the last two axes."""
    return 0.5 * (P + np.swapaxes(P, -1, -2))


def expm(A) -> np.ndarray:
    """e^A by scaling and squaring with a Taylor polynomial of degree 18 (|A / 2^s|_1 <= 1/2:
    truncation below 1e-22 relative)."""
    A = np.asarray(A, dtype=float)
    norm = float(np.linalg.norm(A, 1))
    squarings = max(0, int(np.ceil(np.log2(norm / 0.5)))) if norm > 0.5 else 0
    scaled = A / 2.0 ** squarings
    term, total = np.eye(A.shape[0]), np.eye(A.shape[0])
    for k in range(1, _TAYLOR_TERMS + 1):
        term = term @ scaled / k
        total = total + term
    for _ in range(squarings):
        total = total @ total
    return total


def lyapunov(A, Q) -> np.ndarray:
    """P with A P + P A^T + Q = 0 (A Hurwitz), by the Kronecker form."""
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    identity = np.eye(n)
    P = np.linalg.solve(np.kron(identity, A) + np.kron(A, identity),
                        -np.asarray(Q, dtype=float).reshape(-1))
    return symmetric(P.reshape(n, n))


class JacobianGrid:
    """A(t) on t_j = t0 + j h / 2, j = 0 .. 2N, h = (t_f - t0) / N (N = ceil((t_f - t0) / step)).

    ``jacobians(times)`` returns A at every time, (K, n, n). ``A[2 k]`` is A at the k-th RK4
    node, ``A[2 k + 1]`` at its midpoint.
    """

    def __init__(self, jacobians, t0: float, t_f: float, step: float):
        self.steps = max(1, int(np.ceil((t_f - t0) / step - 1e-9)))
        self.h = (t_f - t0) / self.steps
        self.times = t0 + 0.5 * self.h * np.arange(2 * self.steps + 1)
        self.times[-1] = t_f
        self.A = np.asarray(jacobians(self.times), dtype=float)


def at_node(C, j: int) -> np.ndarray:
    """C at grid node j: C itself (p, n), or C[j] of a per-node array (2N + 1, p, n)."""
    return C[j] if C.ndim == 3 else C


def continuous_riccati(grid: JacobianGrid, P0, C, V, W):
    """Forward Kalman-Bucy Riccati on the grid's [t0, t_f] by RK4.

    ``C`` is (p, n), or (2N + 1, p, n) at the grid's nodes (a nonlinear h's Jacobian).

    Returns
    -------
    times (N + 1,), P (N + 1, n, n), dP/dt (N + 1, n, n)
    """
    C = np.asarray(C, dtype=float)
    nodes = C if C.ndim == 3 else C[None]
    CVC = np.einsum("kpi,kpj->kij", nodes, np.linalg.solve(V, nodes))
    CVC = CVC if C.ndim == 3 else CVC[0]

    def derivative(j, P):
        A = grid.A[j]
        return symmetric(A @ P + P @ A.T + W - P @ at_node(CVC, j) @ P)

    h, P = grid.h, np.asarray(P0, dtype=float)
    values, slopes = [P], [derivative(0, P)]
    for k in range(grid.steps):
        k1 = slopes[-1]
        k2 = derivative(2 * k + 1, P + h / 2 * k1)
        k3 = derivative(2 * k + 1, P + h / 2 * k2)
        k4 = derivative(2 * k + 2, P + h * k3)
        P = symmetric(P + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4))
        if not np.all(np.isfinite(P)):
            raise FloatingPointError(f"the filter Riccati equation diverged at t = "
                                     f"{grid.times[2 * k + 2]:.6g}")
        values.append(P)
        slopes.append(derivative(2 * k + 2, P))
    return grid.times[::2].copy(), np.array(values), np.array(slopes)


def fixed_gain_continuous(A, C, V, W, L, P_start, t_start: float, horizon: float):
    """The error covariance under the fixed gain L on [t_start, t_start + horizon], in closed
    form (module docstring). Returns times (POST_POINTS,), P (POST_POINTS, n, n)."""
    closed = A - L @ C
    stationary = lyapunov(closed, W + L @ V @ L.T)
    times = np.linspace(t_start, t_start + horizon, POST_POINTS)
    step = expm(closed * (times[1] - times[0]))
    P, gap, values = [], P_start - stationary, []
    for _ in times:
        values.append(symmetric(stationary + gap))
        gap = step @ gap @ step.T
    P = np.array(values)
    return times, P


def van_loan(A, W, h: float) -> tuple[np.ndarray, np.ndarray]:
    """(Phi, W_d) = (e^{A h}, int_0^h e^{A s} W e^{A^T s} ds) by one matrix exponential."""
    n = A.shape[0]
    block = np.zeros((2 * n, 2 * n))
    block[:n, :n], block[:n, n:], block[n:, n:] = -A, W, A.T
    F = expm(block * h)
    phi = F[n:, n:].T
    return phi, symmetric(phi @ F[:n, n:])


def kalman_update(P, C, V) -> tuple[np.ndarray, np.ndarray]:
    """(M, P^+) of one measurement update in Joseph form."""
    S = C @ P @ C.T + V
    M = np.linalg.solve(S, C @ P).T
    I_MC = np.eye(P.shape[0]) - M @ C
    return M, symmetric(I_MC @ P @ I_MC.T + M @ V @ M.T)


def fixed_update(P, M, C, V) -> np.ndarray:
    """P^+ of an update with a given gain M (Joseph form holds for any gain)."""
    I_MC = np.eye(P.shape[0]) - M @ C
    return symmetric(I_MC @ P @ I_MC.T + M @ V @ M.T)


def sampled_riccati(grid: JacobianGrid, samples: int, P0, C, V, W):
    """The continuous-discrete filter along the reference at its first ``samples`` samples.

    ``grid`` has SUBSTEPS_PER_SAMPLE RK4 steps per sample period. Returns the update gains
    (K, n, p), the grid times (with each sample time twice: before and after its update),
    the covariances on that grid, and the a-priori covariance at the next sample. ``C`` is
    (p, n) or per grid node (2N + 1, p, n).
    """
    C = np.asarray(C, dtype=float)
    def derivative(j, P):
        A = grid.A[j]
        return A @ P + P @ A.T + W

    h, P = grid.h, np.asarray(P0, dtype=float)
    gains, times, covariances = [], [], []
    for k in range(samples):
        times.append(grid.times[2 * SUBSTEPS_PER_SAMPLE * k])
        covariances.append(P)
        M, P = kalman_update(P, at_node(C, 2 * SUBSTEPS_PER_SAMPLE * k), V)
        gains.append(M)
        for j in range(SUBSTEPS_PER_SAMPLE):
            node = 2 * (SUBSTEPS_PER_SAMPLE * k + j)
            times.append(grid.times[node])
            covariances.append(P)
            if node + 2 >= grid.A.shape[0]:
                break
            k1 = derivative(node, P)
            k2 = derivative(node + 1, P + h / 2 * k1)
            k3 = derivative(node + 1, P + h / 2 * k2)
            k4 = derivative(node + 2, P + h * k3)
            P = symmetric(P + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4))
    return np.array(gains), np.array(times), np.array(covariances), P


def fixed_gain_sampled(A, C, V, W, M, P_prior, first_sample: float, sample_period: float,
                       samples: int):
    """The same grid as :func:`sampled_riccati` with the fixed gain M on the goal's A.

    ``P_prior`` is the a-priori covariance at ``first_sample``. Returns times, covariances.
    """
    h = sample_period / SUBSTEPS_PER_SAMPLE
    phi, Wd = van_loan(A, W, h)
    P, times, covariances = P_prior, [], []
    for k in range(samples):
        t_k = first_sample + k * sample_period
        times.extend([t_k, t_k])
        covariances.append(P)
        P = fixed_update(P, M, C, V)
        covariances.append(P)
        for j in range(1, SUBSTEPS_PER_SAMPLE + 1):
            P = symmetric(phi @ P @ phi.T + Wd)
            if j < SUBSTEPS_PER_SAMPLE:
                times.append(t_k + j * h)
                covariances.append(P)
    return np.array(times), np.array(covariances)


def interpolate(times: np.ndarray, values: np.ndarray, t: float) -> np.ndarray:
    """Linear interpolation, right-continuous at repeated times (a jump), held at both ends."""
    if t < times[0]:
        return values[0].copy()
    if t >= times[-1]:
        return values[-1].copy()
    i = int(np.searchsorted(times, t, side="right")) - 1
    span = times[i + 1] - times[i]
    weight = 0.0 if span <= 0 else (t - times[i]) / span
    return (1.0 - weight) * values[i] + weight * values[i + 1]


def hermite_coefficients(times, values, derivatives) -> np.ndarray:
    """Local cubic Hermite coefficients (S, rows, cols, 4) of matrix samples and slopes."""
    h = np.diff(times)[:, None, None]
    p0, p1, d0, d1 = values[:-1], values[1:], derivatives[:-1], derivatives[1:]
    c2 = (3.0 * (p1 - p0) / h - 2.0 * d0 - d1) / h
    c3 = (2.0 * (p0 - p1) / h + d0 + d1) / h ** 2
    return np.stack([p0, d0, c2, c3], axis=-1)
