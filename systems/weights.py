"""Validation of quadratic weight matrices, shared by every stage.

Trajectory optimization weighs u'Ru and (x - x_g)'Q(x - x_g) (eq. 2.1.3a); the
two LQR stages (eq. 3.2.19-3.2.20, 3.3.4, 3.3.9) weigh

.. math::

    J = \\bar x^T(t_f) Q_f \\bar x(t_f)
        + \\int [\\bar x^T Q \\bar x + \\bar u^T R \\bar u] \\, dt,

with Q = Q^T >= 0, R = R^T > 0 and Q_f = Q_f^T >= 0 (> 0 for the square-root
Riccati method). Drake reports a non-symmetric or indefinite weight late and
sometimes as ``SystemExit``; these functions reject such input first, with
an error that names the argument and the fix.
"""

from __future__ import annotations

import numpy as np

from systems.errors import DimensionError, MatrixConditionError

SYMMETRY_TOLERANCE = 1e-9
"""Largest |W - W^T|_max / max(1, |W|_max) accepted as symmetric."""

DEFINITENESS_TOLERANCE = 1e-12
"""Eigenvalues above -tol * max(1, |W|_max) count as >= 0; above +tol * ... as > 0."""


def as_square_matrix(value, size: int, name: str) -> np.ndarray:
    """``value`` as a float (size, size) matrix; a scalar is accepted when size == 1.

    Raises
    ------
    DimensionError
        If the shape is not (size, size).
    """
    matrix = np.asarray(value, dtype=float)
    if matrix.ndim == 0 and size == 1:
        matrix = matrix.reshape(1, 1)
    if matrix.shape != (size, size):
        raise DimensionError(
            f"{name} must be a ({size}, {size}) matrix to match the plant, got shape "
            f"{matrix.shape}; pass a {size}x{size} array"
        )
    if not np.all(np.isfinite(matrix)):
        raise MatrixConditionError(f"{name} contains NaN or inf entries; give finite weights")
    return matrix


def _check_symmetric(matrix: np.ndarray, name: str) -> None:
    scale = max(1.0, float(np.max(np.abs(matrix))))
    asymmetry = float(np.max(np.abs(matrix - matrix.T))) / scale
    if asymmetry > SYMMETRY_TOLERANCE:
        raise MatrixConditionError(
            f"{name} is not symmetric (relative |{name} - {name}^T|_max = {asymmetry:.3e}); "
            f"use ({name} + {name}.T) / 2 if that is what you mean"
        )


def _smallest_eigenvalue(matrix: np.ndarray) -> tuple[float, float]:
    """(smallest eigenvalue, tolerance scale) of the symmetric part."""
    symmetric = 0.5 * (matrix + matrix.T)
    scale = max(1.0, float(np.max(np.abs(symmetric))))
    return float(np.min(np.linalg.eigvalsh(symmetric))), scale


def validated_positive_semidefinite(value, size: int, name: str) -> np.ndarray:
    """A symmetric positive semidefinite (size, size) weight, such as Q (eq. 3.3.4).

    Raises
    ------
    DimensionError, MatrixConditionError
    """
    return _validated_definite(value, size, name, strict=False)


def validated_positive_definite(value, size: int, name: str) -> np.ndarray:
    """A symmetric positive definite (size, size) weight, such as R (eq. 3.3.4).

    Raises
    ------
    DimensionError, MatrixConditionError
    """
    return _validated_definite(value, size, name, strict=True)


def _validated_definite(value, size: int, name: str, strict: bool) -> np.ndarray:
    matrix = as_square_matrix(value, size, name)
    _check_symmetric(matrix, name)
    smallest, scale = _smallest_eigenvalue(matrix)
    bound = DEFINITENESS_TOLERANCE * scale
    if (smallest <= bound) if strict else (smallest < -bound):
        kind, relation = ("positive definite", "> 0") if strict else (
            "positive semidefinite", ">= 0")
        raise MatrixConditionError(
            f"{name} must be {kind}, but its smallest eigenvalue is {smallest:.6g}; "
            f"make every eigenvalue {relation} (e.g. a diagonal with entries {relation})"
        )
    return 0.5 * (matrix + matrix.T)


def validated_weights(Q, R, n: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """(Q, R) checked against the plant's n and m: Q = Q^T >= 0 (n x n), R = R^T > 0 (m x m)."""
    return validated_positive_semidefinite(Q, n, "Q"), validated_positive_definite(R, m, "R")
