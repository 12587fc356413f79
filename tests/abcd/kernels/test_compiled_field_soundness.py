"""Soundness of the compiled kernel on 4-D and 5-D grids in every dimension order.

The plant x_i' = -0.5 x_i + 0.05 sum_j x_j + u_i + w_i, with the inputs 0 and +-0.5 e_i, is
symmetric under permutations of its coordinates, so one compiled kernel serves every order,
while the grid (per-dimension counts and widths) is permuted: what changes with the order is
the index arithmetic.
True successors -- fine RK4 under piecewise-constant admissible disturbances, from random
points of random cells -- must lie in their post boxes, and ``verify_controller`` must find
no violation of a reach controller.
"""

import itertools
import math

import numpy as np
import pytest

from systems.abcd import (
    AbstractionOptions,
    Controller,
    GrowthBound,
    UniformGrid,
    compute_abstraction,
    solve_reach,
    verify_controller,
)
from systems.abcd.kernels.compiled_field import CompiledField
from systems.abcd.successor import rk4_flow
from systems.box import Box
from systems.plants import Plant

W = 0.02
COUNTS = np.array([6, 7, 8, 9, 5])
ETA = np.array([0.2, 0.25, 0.3, 0.22, 0.27])
FINE_SUBSTEPS = 64
PAIRS_PER_ORDER = 400


def symmetric_plant(n: int) -> Plant:
    def vector_field(x, u):
        total = sum(x[j] for j in range(n))
        return [-0.5 * x[i] + 0.05 * total + u[i] for i in range(n)]

    L = -0.5 * np.eye(n) + 0.05 * np.ones((n, n))  # the constant Jacobian, a Metzler matrix
    return Plant(f"symmetric_{n}d", vector_field, tuple(f"x{i}" for i in range(n)),
                 tuple(f"u{i}" for i in range(n)), Box(-0.5 * np.ones(n), 0.5 * np.ones(n)),
                 growth_bound=lambda u, box: L)


def _true_successors(plant, x0, U, tau, rng):
    x = x0.copy()
    for _ in range(4):  # w piecewise constant on 4 pieces of tau, at vertices or inside
        w = W * np.where(rng.uniform(size=x.shape) < 0.5, rng.choice([-1.0, 1.0], size=x.shape),
                         rng.uniform(-1.0, 1.0, size=x.shape))

        def field(X, V, w=w):
            return plant.f_batch(X, V) + w

        x = rk4_flow(field, x, U, tau / 4, FINE_SUBSTEPS // 4)
    return x


@pytest.mark.slow
@pytest.mark.parametrize("n", [4, 5])
def test_true_successors_lie_in_the_posts_in_every_dimension_order(n):
    plant = symmetric_plant(n)
    field = CompiledField(plant)
    inputs = np.vstack([np.zeros(n), 0.5 * np.eye(n), -0.5 * np.eye(n)])
    growth = GrowthBound(matrix=plant.growth_bound_matrix, box=Box(-10 * np.ones(n),
                                                                   10 * np.ones(n)),
                         disturbance_bound=np.full(n, W))
    rng = np.random.default_rng(n)
    verified = 0
    for index, order in enumerate(itertools.permutations(range(n))):
        counts, eta = COUNTS[:n][list(order)], ETA[:n][list(order)]
        half = 0.5 * counts * eta
        grid = UniformGrid.from_box(Box(-half, half), eta)
        a = compute_abstraction(field, grid, inputs, growth,
                                AbstractionOptions(tau=0.5, substeps=5, kernel="compiled"))
        local = rng.integers(0, a.num_cells, size=PAIRS_PER_ORDER)
        j = rng.integers(0, a.num_inputs, size=PAIRS_PER_ORDER)
        x0 = grid.centers(a.domain_cells[local]) + rng.uniform(-0.5, 0.5, (local.size, n)) * eta
        x = _true_successors(plant, x0, a.inputs[j], a.tau, rng)
        lo, ext = a.post_box(local, j)
        live = ext[:, 0] > 0
        k, _ = grid.point_to_multi(x)
        inside = np.all((k >= lo) & (k < lo + ext), axis=1)
        assert live.sum() > PAIRS_PER_ORDER // 4, order
        assert np.all(inside[live]), (order, np.count_nonzero(~inside[live]))
        if index % 6 == 0:  # and the controller, by verify_controller
            goal = grid.cells_inside(Box(-1.5 * eta, 1.5 * eta))
            controller = Controller.from_synthesis(a, solve_reach(a, goal))
            result = verify_controller(plant, a, controller, samples=150,
                                       disturbance=np.full(n, W),
                                       rng=np.random.default_rng(index))
            assert result.violations == 0, (order, result.by_kind)
            verified += 1
    assert verified == -(-math.factorial(n) // 6)
