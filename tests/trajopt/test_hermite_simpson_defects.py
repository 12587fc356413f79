"""Hermite-Simpson defects: the analytic Jacobian blocks against central differences."""

import numpy as np
import pytest

from systems.plants import Pendulum
from systems.plants.cart_pole import cartpole
from systems.trajopt.dynamics import dynamics_derivatives
from systems.trajopt.hermite_simpson_defects import block_structure, defects_and_blocks

DIFFERENCE_STEP = 1e-6
DIFFERENCE_TOLERANCE = 1e-6
"""Central differences with step 1e-6 are accurate to ~1e-9 on these smooth defects."""


def _numeric(dynamics, values, N, free, t_f, midpoint):
    blocks = np.zeros(defects_and_blocks(dynamics, values, N, free, t_f, midpoint)[1].shape)
    for j in range(values.shape[1]):
        step = np.zeros_like(values)
        step[:, j] = DIFFERENCE_STEP
        plus = defects_and_blocks(dynamics, values + step, N, free, t_f, midpoint)[0]
        minus = defects_and_blocks(dynamics, values - step, N, free, t_f, midpoint)[0]
        blocks[:, :, j] = (plus - minus) / (2 * DIFFERENCE_STEP)
    return blocks


@pytest.mark.parametrize("midpoint", [False, True])
@pytest.mark.parametrize("free", [False, True])
@pytest.mark.parametrize("plant", [Pendulum(), cartpole()], ids=lambda p: p.name)
def test_blocks_match_central_differences(plant, free, midpoint):
    dynamics = dynamics_derivatives(plant)
    n, m = plant.n, plant.m
    width = 2 * (n + m) + (m if midpoint else 0) + int(free)
    values = np.random.default_rng(1).normal(size=(5, width))
    if free:
        values[:, -1] = 2.0
    _, blocks = defects_and_blocks(dynamics, values, 10, free, 2.0, midpoint)
    numeric = _numeric(dynamics, values, 10, free, 2.0, midpoint)
    np.testing.assert_allclose(blocks, numeric, atol=DIFFERENCE_TOLERANCE)
    mask = block_structure(dynamics, free, midpoint)
    assert np.all(np.abs(numeric[:, ~mask]) < DIFFERENCE_TOLERANCE)  # nothing outside it
