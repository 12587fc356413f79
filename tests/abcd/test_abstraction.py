"""Algorithm 4 on a system checkable by hand; soundness of the growth bound; memory refusal."""

import numpy as np
import pytest

from systems.abcd import (
    AbstractionOptions,
    GrowthBound,
    PlantAbstractionOptions,
    UniformGrid,
    abstract_plant,
    compute_abstraction,
)
from systems.abcd.successor import rk4_flow
from systems.box import Box
from systems.errors import DimensionError, MemoryLimitError
from systems.plants import Pendulum, Unicycle
from tests.abcd.conftest import line_field

FINE_SUBSTEPS = 200
"""Steps of the 'true' successor; its error (~1e-12) is far below the cell size."""


def test_line_transitions_by_hand(line_abstraction):
    a = line_abstraction
    assert a.num_cells == 11 and a.num_inputs == 3
    for k in range(11):
        expected = {0: [k - 2, k - 1], 1: [k - 1, k, k + 1], 2: [k + 1, k + 2]}
        for j, cells in expected.items():
            post = a.post_cells(k, j).tolist()
            if min(cells) < 0 or max(cells) > 10:
                assert post == [], (k, j, post)
            else:
                assert post == cells, (k, j, post)
    assert a.num_transitions == 2 * 9 + 3 * 9 + 2 * 9
    assert a.bytes_per_transition > 0


def test_domain_restriction_and_avoid_empty_posts():
    grid = UniformGrid.from_box(Box([0.0], [1.0]), [0.1])
    domain = np.ones(11, dtype=bool)
    domain[6] = False
    avoid = np.zeros(11, dtype=bool)
    avoid[2] = True
    growth = GrowthBound(matrix=lambda u, box: np.zeros((1, 1)))
    a = compute_abstraction(line_field, grid, np.array([[1.0]]), growth,
                            AbstractionOptions(tau=0.125), domain=domain, avoid=avoid)
    assert a.num_cells == 10
    local = {int(c): i for i, c in enumerate(a.domain_cells)}
    assert a.post_cells(local[3], 0).tolist() == [4, 5]
    assert a.post_cells(local[4], 0).tolist() == []  # {5, 6} leaves the domain
    assert a.post_cells(local[5], 0).tolist() == []
    assert a.post_cells(local[2], 0).tolist() == []  # avoid source


def _check_soundness(plant, grid, inputs, abstraction, w_bound, rng, samples):
    """True successors of random points under random w lie in the post box (or F2 is empty)."""
    local = rng.integers(0, abstraction.num_cells, size=samples)
    cells = abstraction.domain_cells[local]
    x0 = grid.centers(cells) + rng.uniform(-0.5, 0.5, size=(samples, grid.dim)) * grid.eta
    for j in range(inputs.shape[0]):
        U = np.broadcast_to(inputs[j], (samples, plant.m))
        x = x0.copy()
        for _ in range(4):  # w piecewise constant on 4 pieces of tau
            w = rng.uniform(-1, 1, size=x.shape) * w_bound

            def f(X, U, w=w):
                return plant.f_batch(X, U) + w

            x = rk4_flow(f, x, U, abstraction.tau / 4, FINE_SUBSTEPS // 4)
        lo, ext = abstraction.post_box(local, np.full(samples, j))
        live = ext[:, 0] > 0
        k, _ = grid.point_to_multi(x)
        inside = np.all((k >= lo) & (k < lo + ext), axis=1)
        assert np.all(inside[live]), f"input {j}: {np.count_nonzero(~inside[live])} escapes"


def test_growth_bound_soundness_unicycle_with_disturbance():
    plant = Unicycle()
    grid = UniformGrid.from_box(Box([-0.3, -0.3, 1.2], [0.3, 0.3, 1.9]), [0.05, 0.05, 0.05])
    input_grid = UniformGrid.from_box(plant.input_box, [1.2, 1.2])
    w = np.array([0.0, 0.05, 0.05])
    a = abstract_plant(plant, grid, input_grid,
                       PlantAbstractionOptions(AbstractionOptions(tau=0.1), disturbance_bound=w))
    _check_soundness(plant, grid, input_grid.centers(), a, w, np.random.default_rng(5), 400)


def test_growth_bound_soundness_pendulum_no_invariance():
    plant = Pendulum(input_limit=4.0)
    grid = UniformGrid.from_box(Box([2.8, -0.5], [3.3, 0.5]), [0.01, 0.05])
    input_grid = UniformGrid.from_box(plant.input_box, [2.0])
    w = np.array([0.05, 0.05])
    a = abstract_plant(plant, grid, input_grid,
                       PlantAbstractionOptions(AbstractionOptions(tau=0.02), disturbance_bound=w))
    assert a.valid_pairs.any()
    _check_soundness(plant, grid, input_grid.centers(), a, w, np.random.default_rng(6), 400)


def test_translation_invariance_gives_the_same_relation():
    plant = Unicycle()
    grid = UniformGrid.from_box(Box([-0.2, -0.2, 1.3], [0.2, 0.2, 1.8]), [0.05, 0.05, 0.05])
    input_grid = UniformGrid.from_box(plant.input_box, [1.2, 1.2])
    results = []
    for shortcut in (True, False):
        options = PlantAbstractionOptions(AbstractionOptions(
            tau=0.1, use_translation_invariance=shortcut), growth_box=Box([-1, -1, 1], [1, 1, 2]))
        results.append(abstract_plant(plant, grid, input_grid, options))
    np.testing.assert_array_equal(results[0].post_offset, results[1].post_offset)
    np.testing.assert_array_equal(results[0].post_extent, results[1].post_extent)


@pytest.mark.parametrize("tau", [0.1, 0.15, 0.2])
def test_translation_invariance_ties_are_recomputed_exactly(tau):
    """With z = 0 the post edges of x' = u fall exactly on cell boundaries: every entry is a tie."""
    grid = UniformGrid.from_box(Box([0.0], [1.0]), [0.1])
    inputs = np.array([[-1.0], [-0.5], [0.0], [0.5], [1.0]])
    growth = GrowthBound(matrix=lambda u, box: np.zeros((1, 1)))
    results = [compute_abstraction(line_field, grid, inputs, growth,
                                   AbstractionOptions(tau=tau, measurement_error=np.zeros(1)),
                                   invariant_dims=dims) for dims in ((0,), ())]
    np.testing.assert_array_equal(results[0].post_offset, results[1].post_offset)
    np.testing.assert_array_equal(results[0].post_extent, results[1].post_extent)
    assert results[0].num_transitions == results[1].num_transitions > 0


def test_refuses_before_allocating_what_does_not_fit():
    grid = UniformGrid.from_box(Box([0.0, 0.0], [1.0, 1.0]), [0.001, 0.001])
    growth = GrowthBound(matrix=lambda u, box: np.zeros((2, 2)))
    with pytest.raises(MemoryLimitError) as info:
        compute_abstraction(line_field, grid, np.zeros((400, 2)), growth,
                            AbstractionOptions(tau=0.1, memory_limit_bytes=10**9))
    assert info.value.required_bytes > 10**9
    assert "MiB" in str(info.value)


def test_dimension_mismatch_is_named():
    plant = Unicycle()
    grid = UniformGrid.from_box(Box([0.0, 0.0], [1.0, 1.0]), [0.5, 0.5])
    with pytest.raises(DimensionError, match="n = 3"):
        abstract_plant(plant, grid, UniformGrid.from_box(plant.input_box, [1.2, 1.2]),
                       PlantAbstractionOptions(AbstractionOptions(tau=0.1)))
    growth = GrowthBound(matrix=lambda u, box: np.zeros((2, 2)))
    with pytest.raises(DimensionError, match="domain"):
        compute_abstraction(line_field, grid, np.zeros((1, 2)), growth,
                            AbstractionOptions(tau=0.1), domain=np.ones(3, dtype=bool))


def test_save_load_round_trip_is_exact_and_synthesis_reruns(line_abstraction, tmp_path):
    from systems.abcd import solve_reach
    from systems.abcd.abstraction import Abstraction

    path = line_abstraction.save(tmp_path / "line")
    loaded = Abstraction.load(path)
    assert loaded.grid == line_abstraction.grid and loaded.tau == line_abstraction.tau
    for name in ("inputs", "domain_cells", "avoid_cells", "post_offset", "post_extent", "radii",
                 "measurement_error", "offset_min", "offset_max"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(line_abstraction, name))
    assert loaded.num_transitions == line_abstraction.num_transitions
    target = np.zeros(line_abstraction.grid.num_cells, dtype=bool)
    target[-1] = True
    np.testing.assert_array_equal(solve_reach(loaded, target).value,
                                  solve_reach(line_abstraction, target).value)
