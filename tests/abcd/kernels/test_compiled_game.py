"""The compiled synthesis fixed points give the numpy fixed points' results, in every
dimension order, with periodic dimensions, for reach, reach-avoid, reach-and-stay and safety."""

import itertools

import numpy as np
import pytest

from systems.abcd import (
    AbstractionOptions,
    GrowthBound,
    PlantAbstractionOptions,
    SynthesisOptions,
    UniformGrid,
    abstract_plant,
    compute_abstraction,
    solve_reach,
    solve_reach_stay,
    solve_safe,
)
from systems.abcd.kernels.game_kernel import packing
from systems.box import Box
from systems.errors import ParameterError
from systems.plants.scots_vehicle import (
    SCOTS_VEHICLE_TARGET,
    ScotsVehicle,
    scots_obstacle_cells,
)

RESULT_FIELDS = ("winning", "value", "input_index", "iterations")


def _both(solve, abstraction, *sets, cost=None):
    out = []
    for fixed_point in ("compiled", "numpy"):
        out.append(solve(abstraction, *sets, options=SynthesisOptions(input_cost=cost,
                                                                      fixed_point=fixed_point)))
    return out


def assert_same_result(a, b):
    for name in RESULT_FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    if a.allowed is not None or b.allowed is not None:
        np.testing.assert_array_equal(a.allowed, b.allowed)


def _random_abstraction(n, order, rng, periodic):
    """x' = A x + B u + w on a grid with per-dimension counts and widths, in ``order``."""
    counts = np.array([5, 6, 7, 8, 9][:n])[list(order)]
    eta = np.array([0.3, 0.25, 0.2, 0.35, 0.28][:n])[list(order)]
    periodic = tuple(np.array(periodic[:n])[list(order)])
    half = 0.5 * eta * counts
    grid = UniformGrid.from_box(Box(-half, half), eta, periodic=periodic)
    A = np.diag(rng.uniform(-0.6, 0.2, size=n))
    A[:, np.array(periodic)] = 0.0  # f may not depend on a wrapped coordinate
    B = np.eye(n)

    def field(X, U):
        return X @ A.T + U @ B.T

    L = np.where(np.eye(n, dtype=bool), A, np.abs(A))
    growth = GrowthBound(matrix=lambda u, box: L, disturbance_bound=np.full(n, 0.02))
    levels = [-0.6, 0.0, 0.6] if n <= 3 else [-0.6, 0.6]
    inputs = np.array(list(itertools.product(*[levels] * n)))
    avoid = rng.uniform(size=grid.num_cells) < 0.05
    return compute_abstraction(field, grid, inputs, growth, AbstractionOptions(tau=0.4),
                               avoid=avoid), avoid


@pytest.mark.slow
@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_fixed_points_agree_in_every_dimension_order(n):
    rng = np.random.default_rng(40 + n)
    orders = list(itertools.permutations(range(n)))
    if n == 5:  # the 10 rotations of both directions: every dimension in every position
        orders = [tuple(np.roll(np.arange(n)[::step], k)) for step in (1, -1) for k in range(n)]
    periodic = (False, True, False, False, True)
    for order in orders:
        a, avoid = _random_abstraction(n, order, rng, periodic)
        centre = np.abs(a.grid.centers(a.domain_cells)) <= 0.5 * a.grid.eta + 1e-9
        goal = np.zeros(a.grid.num_cells, dtype=bool)
        goal[a.domain_cells] = np.all(centre | np.array(a.grid.periodic), axis=1)
        cost = rng.uniform(size=a.num_inputs)
        assert_same_result(*_both(solve_reach, a, goal, cost=cost))
        assert_same_result(*_both(solve_reach, a, goal, avoid))
        safe = np.ones(a.grid.num_cells, dtype=bool)
        assert_same_result(*_both(solve_safe, a, safe, cost=cost))
        try:
            assert_same_result(*_both(solve_reach_stay, a, goal, avoid))
        except ParameterError as error:  # an empty kept goal is a legitimate random outcome
            assert "safety game on the target is empty" in str(error)


def test_fixed_points_agree_on_scots_vehicle_and_the_count_of_winning_cells():
    plant = ScotsVehicle()
    grid = UniformGrid.from_box(plant.state_box, [0.2, 0.2, 0.2])
    avoid = scots_obstacle_cells(grid)
    a = abstract_plant(plant, grid, UniformGrid.from_box(plant.input_box, [0.3, 0.3]),
                       PlantAbstractionOptions(AbstractionOptions(tau=0.3)), avoid=avoid)
    target = grid.cells_inside(SCOTS_VEHICLE_TARGET)
    compiled, numpy_fixed_point = _both(solve_reach, a, target, avoid,
                                   cost=np.sum(a.inputs**2, axis=1))
    assert_same_result(compiled, numpy_fixed_point)
    assert compiled.num_winning == 48158 and compiled.iterations == 474


def test_packing_of_witness_positions():
    shifts, masks, dtype = packing([5, 1, 300])
    assert shifts.tolist() == [0, 3, 4] and masks.tolist() == [7, 1, 511] and dtype == np.uint32
    assert packing([2**20, 2**20])[2] == np.uint64
    with pytest.raises(ValueError, match="bits"):
        packing([2**16] * 4)
