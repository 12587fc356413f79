"""The observability rank tests that a measurement model must pass before a filter is designed.

At the goal, the linearization (A_f, C) must be observable: the Kalman rank

.. math::

    \\operatorname{rank} \\mathcal O = n, \\qquad
    \\mathcal O = [C; C A_f; \\dots; C A_f^{n-1}],

(else the steady-state filter of the goal has a mode it never sees: Drake's
steady-state Kalman filter needs detectability, and the estimate of a neutral mode, such
as the cart's position when only the angle is measured, drifts). Along the
reference, the linear time-varying system x̄' = A(t) x̄, ȳ = C x̄ must be
observable on [t0, t_f]: its observability Gramian

.. math::

    M(t_f) = \\int_{t_0}^{t_f} \\Phi(s, t_0)^T C^T C \\Phi(s, t_0) \\, ds, \\qquad
    \\dot \\Phi = A(s) \\Phi, \\; \\Phi(t_0, t_0) = I

must be nonsingular (rank n); it is integrated by RK4 on the filter's grid of A(t).
Both ranks use the singular values, relative to the largest, with the tolerance
:data:`RANK_TOLERANCE`.
"""

from __future__ import annotations

import numpy as np

from systems.errors import UnobservableError
from systems.estimation.covariance import JacobianGrid, at_node
from systems.plants.plant import Plant

RANK_TOLERANCE = 1e-9
"""A singular value below RANK_TOLERANCE * (largest singular value) counts as zero."""

def observability_matrix(A, C) -> np.ndarray:
    """[C; C A; ...; C A^{n-1}], shape (p n, n)."""
    A, C = np.asarray(A, dtype=float), np.asarray(C, dtype=float)
    blocks, block = [], C
    for _ in range(A.shape[0]):
        blocks.append(block)
        block = block @ A
    return np.vstack(blocks)


def numerical_rank(matrix) -> tuple[int, np.ndarray]:
    """(rank, right singular vectors of the zero singular values as columns)."""
    _, sigma, vt = np.linalg.svd(np.asarray(matrix, dtype=float))
    scale = sigma[0] if sigma.size and sigma[0] > 0 else 1.0
    rank = int(np.sum(sigma > RANK_TOLERANCE * scale))
    return rank, vt[rank:].T


def check_observable_at_goal(plant: Plant, A, C, state_names=None) -> None:
    """UnobservableError unless (A, C) passes the Kalman rank test (rank O = n).

    The message names the unobservable direction in the plant's state names and the fix.
    """
    rank, null = numerical_rank(observability_matrix(A, C))
    n = np.asarray(A).shape[0]
    if rank < n:
        raise UnobservableError(
            f"the measurement model of {plant.name} is not observable at the goal: rank of "
            f"[C; CA; ...; CA^{n - 1}] is {rank} < n = {n}; the unobservable direction is "
            f"{_direction(null[:, 0], state_names or plant.state_names)}. Measure a state "
            f"that this direction moves (add a row to C, e.g. measure_states(plant, names, V) "
            f"with more names)", where="goal", rank=rank)


def observability_gramian(grid: JacobianGrid, C) -> np.ndarray:
    """The observability Gramian M(t_f) of the linearization on ``grid`` (module docstring),
    by RK4 on (Phi, M) with A from the grid; ``C`` is (p, n) or per grid node (2N + 1, p, n)."""
    C = np.asarray(C, dtype=float)
    nodes = C if C.ndim == 3 else C[None]
    CtC = np.einsum("kpi,kpj->kij", nodes, nodes)
    CtC = CtC if C.ndim == 3 else CtC[0]
    n = CtC.shape[-1]

    def derivative(j, phi):
        return grid.A[j] @ phi, phi.T @ at_node(CtC, j) @ phi

    phi, gramian, h = np.eye(n), np.zeros((n, n)), grid.h
    for k in range(grid.steps):
        a1, m1 = derivative(2 * k, phi)
        a2, m2 = derivative(2 * k + 1, phi + h / 2 * a1)
        a3, m3 = derivative(2 * k + 1, phi + h / 2 * a2)
        a4, m4 = derivative(2 * k + 2, phi + h * a3)
        phi = phi + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        gramian = gramian + h / 6 * (m1 + 2 * m2 + 2 * m3 + m4)
    return 0.5 * (gramian + gramian.T)


def check_observable_along(plant: Plant, grid: JacobianGrid, C) -> None:
    """UnobservableError unless the Gramian along the reference (on ``grid``) has rank n."""
    gramian = observability_gramian(grid, C)
    rank, null = numerical_rank(gramian)
    if rank < plant.n:
        t0, t_f = grid.times[0], grid.times[-1]
        raise UnobservableError(
            f"the measurement model of {plant.name} is not observable along the reference on "
            f"[{t0:g}, {t_f:g}] s: its observability Gramian has rank "
            f"{rank} < n = {plant.n}; never seen: {_direction(null[:, 0], plant.state_names)}. "
            f"Measure more states (add rows to C)", where="reference", rank=rank)


def _direction(vector: np.ndarray, names) -> str:
    vector = vector / np.max(np.abs(vector))
    terms = [f"{value:+.3g} {name}" for value, name in zip(vector, names, strict=True)
             if abs(value) > 1e-6]
    return " ".join(terms)
