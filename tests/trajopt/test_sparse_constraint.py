"""SegmentConstraint: chunks, the AutoDiff convention with any seed, the clock."""

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

from systems.trajopt.sparse_constraint import (
    CLOCK,
    GradientCost,
    SegmentConstraint,
    chunk_count,
)


def _segments(N: int = 6):
    """g_k = [x_k^2 x_k+1, sin(x_k+1)], local variables (x_k, x_k+1) of z = (x_0..x_N)."""
    columns = np.column_stack([np.arange(N), np.arange(1, N + 1)])

    def evaluate(values):
        a, b = values[:, 0], values[:, 1]
        g = np.column_stack([a * a * b, np.sin(b)])
        blocks = np.zeros((values.shape[0], 2, 2))
        blocks[:, 0, 0], blocks[:, 0, 1], blocks[:, 1, 1] = 2 * a * b, a * a, np.cos(b)
        return g, blocks

    mask = np.array([[True, True], [False, True]])
    return columns, mask, evaluate


@pytest.mark.parametrize("chunks", [1, 2, 6])
def test_chunks_give_the_same_function_and_jacobian(chunks):
    columns, mask, evaluate = _segments()
    reference = SegmentConstraint(columns, mask, evaluate, chunks=1)
    split = SegmentConstraint(columns, mask, evaluate, chunks=chunks)
    assert len(split.chunks) == chunks
    z = np.random.default_rng(0).normal(size=7)
    g1, J1 = reference.jacobian(z)
    g2, J2 = split.jacobian(z)
    np.testing.assert_array_equal(g1, g2)
    np.testing.assert_array_equal(J1, J2)
    stacked = np.concatenate([c(z[c.variables]) for c in split.chunks])
    np.testing.assert_allclose(stacked, g1, atol=1e-15)


def test_autodiff_call_chains_an_arbitrary_seed():
    columns, mask, evaluate = _segments()
    chunk = SegmentConstraint(columns, mask, evaluate, chunks=2).chunks[1]
    z = np.random.default_rng(1).normal(size=chunk.variables.size)
    seed = np.random.default_rng(2).normal(size=(z.size, 3))
    out = chunk(InitializeAutoDiff(z, seed).reshape(-1))
    g, values = chunk.evaluate(z)
    dense = np.zeros((chunk.size, z.size))
    dense[chunk.rows, chunk.columns] = values
    np.testing.assert_allclose(ExtractValue(out).reshape(-1), g)
    np.testing.assert_allclose(ExtractGradient(out), dense @ seed, atol=1e-14)


def test_gradient_cost_and_clock():
    cost = GradientCost(2, lambda z: (float(z @ z), 2 * z))
    calls = CLOCK.calls
    out = cost(InitializeAutoDiff(np.array([1.0, 2.0])).reshape(-1))
    assert out.value() == 5.0 and np.allclose(out.derivatives(), [2.0, 4.0])
    assert cost(np.array([1.0, 1.0])) == 2.0
    assert CLOCK.calls == calls + 2 and CLOCK.seconds > 0


def test_chunk_count_is_between_one_and_n():
    assert chunk_count(10, 12, 5, 1) == 1  # small: one binding
    assert 1 < chunk_count(480, 685, 40, 2) <= 40  # the cart-pole Legendre program
    assert chunk_count(10**6, 10**6, 3, 1) == 3
