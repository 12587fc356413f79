"""Stage 1 of the two-stage design: LQR at the goal (paper Sec. 3.3, eq. 3.3.1-3.3.6).

At the goal equilibrium f(x_f, u_f) = 0 the plant is linearized,
x̄' = A x̄ + B ū with x̄ = x - x_f, ū = u - u_f (eq. 3.3.2-3.3.3), and the
algebraic Riccati equation (eq. 3.2.32)

.. math::

    0 = S A + A^T S - S B R^{-1} B^T S + Q

is solved for S. If S is positive definite, V = x̄^T S x̄ is a Lyapunov
function of the linearized closed loop and x_f is locally asymptotically
stable under u = u_f - K (x - x_f), K = R^{-1} B^T S (Corollary 3.2.1.1,
eq. 3.3.6). Both facts are checked here, not assumed.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from pydrake.systems.controllers import LinearQuadraticRegulator

from systems.errors import SolverFailedError
from systems.plants.plant import EQUILIBRIUM_TOLERANCE, Plant
from systems.validation import finite_array, instance_of, positive_real
from systems.weights import validated_weights

_log = logging.getLogger(__name__)

POSITIVE_DEFINITE_TOLERANCE = 1e-10
"""S counts as positive definite if lambda_min(S) > tol * max(1, |S|_max)."""


@dataclass(frozen=True, eq=False)
class Stage1Result:
    """The stage-1 regulator at (x_f, u_f).

    Attributes
    ----------
    x_f, u_f : ndarray
        The goal equilibrium.
    A, B : ndarray
        Linearization at (x_f, u_f), eq. (3.3.3).
    Q, R : ndarray
        The weights (eq. 3.3.4).
    K : ndarray, shape (m, n)
        K = R^{-1} B^T S, eq. (3.3.6).
    S : ndarray, shape (n, n)
        The positive definite solution of eq. (3.2.32).
    closed_loop_eigenvalues : ndarray
        Eigenvalues of A - B K; all have negative real part.
    """

    x_f: np.ndarray
    u_f: np.ndarray
    A: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    K: np.ndarray
    S: np.ndarray
    closed_loop_eigenvalues: np.ndarray

    def control(self, x) -> np.ndarray:
        """u = u_f - K (x - x_f), eq. (3.3.6)."""
        return self.u_f - self.K @ (np.asarray(x, dtype=float) - self.x_f)


def design_stage1(
    plant: Plant,
    x_f,
    u_f,
    Q,
    R,
    equilibrium_tolerance: float = EQUILIBRIUM_TOLERANCE,
) -> Stage1Result:
    """Infinite-horizon LQR at the goal equilibrium (x_f, u_f), eq. (3.3.1)-(3.3.6).

    Parameters
    ----------
    plant : Plant
    x_f, u_f : array_like
        Goal state and input; must satisfy |f(x_f, u_f)|_inf <= equilibrium_tolerance.
    Q, R : array_like
        Q = Q^T >= 0 (n x n), R = R^T > 0 (m x m).
    equilibrium_tolerance : float

    Returns
    -------
    Stage1Result

    Raises
    ------
    NotAnEquilibriumError
        If (x_f, u_f) is not an equilibrium (from ``plant.linearize``).
    DimensionError, MatrixConditionError, ParameterError
        Bad weights, a goal of the wrong size or not finite, a tolerance that
        is not a finite positive number (a NaN tolerance would pass any residual).
    SolverFailedError
        If the Riccati equation has no stabilizing solution, or S is not
        positive definite (Corollary 3.2.1.1 does not apply).
    """
    instance_of(plant, "design_stage1 plant", Plant)
    x_f = finite_array(x_f, "design_stage1 x_f", (plant.n,))
    u_f = finite_array(u_f, "design_stage1 u_f", (plant.m,))
    equilibrium_tolerance = positive_real(equilibrium_tolerance,
                                          "design_stage1 equilibrium_tolerance")
    Q, R = validated_weights(Q, R, plant.n, plant.m)
    A, B = plant.linearize(x_f, u_f, equilibrium_tolerance)
    try:
        K, S = LinearQuadraticRegulator(A, B, Q, R)
    except RuntimeError as error:
        raise SolverFailedError(
            f"stage 1: the algebraic Riccati equation at the goal of {plant.name} has no "
            f"stabilizing solution ({error}); (A, B) must be stabilizable and (Q, A) "
            f"detectable: choose another goal or a Q that weights every unstable mode",
            status="riccati_failed",
        ) from error
    S = 0.5 * (S + S.T)
    _check_positive_definite(S, plant.name)
    eigenvalues = np.linalg.eigvals(A - B @ K)
    if np.max(eigenvalues.real) >= 0:
        raise SolverFailedError(
            f"stage 1: A - B K at the goal of {plant.name} has eigenvalues {eigenvalues} "
            f"with non-negative real part; the goal is not stabilized",
            status="not_stabilizing",
        )
    _log.info("stage 1 at %s: S eigenvalues %s", plant.name, np.linalg.eigvalsh(S))
    return Stage1Result(
        x_f=x_f,
        u_f=u_f,
        A=A,
        B=B,
        Q=Q,
        R=R,
        K=np.asarray(K, dtype=float),
        S=S,
        closed_loop_eigenvalues=eigenvalues,
    )


def _check_positive_definite(S: np.ndarray, plant_name: str) -> None:
    eigenvalues = np.linalg.eigvalsh(S)
    scale = max(1.0, float(np.max(np.abs(S))))
    if eigenvalues[0] <= POSITIVE_DEFINITE_TOLERANCE * scale:
        raise SolverFailedError(
            f"stage 1: the Riccati solution S at the goal of {plant_name} is not positive "
            f"definite (eigenvalues {eigenvalues}); Corollary 3.2.1.1 needs S > 0: make Q "
            f"positive definite or (Q, A) observable",
            status="S_not_positive_definite",
        )
