"""Weight validation: Q = Q^T >= 0, R = R^T > 0, shapes matching the plant."""

import numpy as np
import pytest

from systems.errors import DimensionError, MatrixConditionError
from systems.weights import (
    validated_positive_definite,
    validated_positive_semidefinite,
    validated_weights,
)


def test_valid_weights_pass_through_and_scalar_r_is_accepted_for_one_input():
    Q, R = validated_weights(np.diag([10.0, 1.0]), 20.0, n=2, m=1)
    np.testing.assert_array_equal(Q, np.diag([10.0, 1.0]))
    np.testing.assert_array_equal(R, [[20.0]])


def test_positive_semidefinite_q_with_a_zero_eigenvalue_is_accepted():
    Q = validated_positive_semidefinite(np.diag([1.0, 0.0]), 2, "Q")
    assert Q[1, 1] == 0.0


def test_non_symmetric_q_is_rejected_naming_q():
    with pytest.raises(MatrixConditionError, match=r"Q is not symmetric"):
        validated_weights([[1.0, 0.5], [0.0, 1.0]], 1.0, n=2, m=1)


def test_indefinite_q_is_rejected():
    with pytest.raises(MatrixConditionError, match=r"Q must be positive semidefinite"):
        validated_weights(np.diag([1.0, -0.1]), 1.0, n=2, m=1)


@pytest.mark.parametrize("R", [0.0, -1.0, np.zeros((1, 1))])
def test_r_not_positive_definite_is_rejected(R):
    with pytest.raises(MatrixConditionError, match=r"R must be positive definite"):
        validated_weights(np.eye(2), R, n=2, m=1)


def test_singular_two_by_two_r_is_rejected():
    with pytest.raises(MatrixConditionError, match=r"R must be positive definite"):
        validated_positive_definite([[1.0, 1.0], [1.0, 1.0]], 2, "R")


@pytest.mark.parametrize(("Q", "R", "name"), [
    (np.eye(3), 1.0, "Q"),
    (np.eye(2), np.eye(2), "R"),
    (np.ones(2), 1.0, "Q"),
])
def test_dimension_mismatch_names_the_argument(Q, R, name):
    with pytest.raises(DimensionError, match=rf"^{name} must be a"):
        validated_weights(Q, R, n=2, m=1)


def test_non_finite_weight_is_rejected():
    with pytest.raises(MatrixConditionError, match="NaN or inf"):
        validated_weights(np.diag([np.nan, 1.0]), 1.0, n=2, m=1)
