"""Small systems whose abstractions can be checked by hand."""

import numpy as np
import pytest

from systems.abcd import AbstractionOptions, GrowthBound, UniformGrid, compute_abstraction
from systems.box import Box


def line_field(X, U):
    """x' = u on a line."""
    return U.copy()


@pytest.fixture
def line_abstraction():
    """x' = u, X = [0, 1] with eta 0.1 (11 cells), U = {-1, 0, 1}, tau = 0.125.

    The post of cell k under u is the cells meeting c_k + u tau +- (eta/2 + 2z):
    u = +1 -> {k+1, k+2}, u = 0 -> {k-1, k, k+1}, u = -1 -> {k-2, k-1}; empty if
    any of them falls off the grid.
    """
    grid = UniformGrid.from_box(Box([0.0], [1.0]), [0.1])
    inputs = np.array([[-1.0], [0.0], [1.0]])
    growth = GrowthBound(matrix=lambda u, box: np.zeros((1, 1)))
    return compute_abstraction(line_field, grid, inputs, growth, AbstractionOptions(tau=0.125))
