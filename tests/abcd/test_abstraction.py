"""Algorithm 4 on a system checkable by hand; soundness of the growth bound; memory refusal."""

import numpy as np
import pytest

import systems.errors as errors
from systems.abcd import (
    AbstractionOptions,
    GrowthBound,
    PlantAbstractionOptions,
    UniformGrid,
    abstract_plant,
    compute_abstraction,
    solve_reach,
)
from systems.abcd.abstraction import Abstraction, _Problem
from systems.abcd.memory import abstraction_bytes
from systems.abcd.successor import rk4_flow
from systems.box import Box
from systems.errors import DimensionError, MemoryLimitError, ParameterError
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


# -- memory: estimate and refuse first ---------------------------------------------------------

REFUSAL_ALLOCATION_BYTES = 8 * 2**20
"""A refused problem may allocate no more than this (the alphabet, small vectors)."""

_ULIMIT_SCRIPT = """
import resource, numpy as np
resource.setrlimit(resource.RLIMIT_AS, (6 * 2**30, 6 * 2**30))
from systems.abcd import AbstractionOptions, GrowthBound, UniformGrid, compute_abstraction
from systems.errors import MemoryLimitError
grid = UniformGrid(np.zeros(3), np.full(3, 0.01), {counts}, (False,) * 3)
try:
    compute_abstraction(lambda X, U: U, grid, np.zeros((101, 3)),
                        GrowthBound(matrix=lambda u, box: np.zeros((3, 3))),
                        AbstractionOptions(tau=0.1))
except MemoryLimitError as error:
    print("refused:", error)
"""


@pytest.mark.slow
@pytest.mark.parametrize("counts", [[1290, 1290, 1290], [737, 737, 737]])
def test_huge_grids_under_ulimit_are_refused_with_memory_limit_error(counts):
    """2.1e9 and 4e8 cells under ``ulimit -v 6G``: MemoryLimitError naming the size, no bare
    numpy MemoryError from a grid-sized mask."""
    import subprocess
    import sys
    from pathlib import Path

    done = subprocess.run([sys.executable, "-c", _ULIMIT_SCRIPT.format(counts=counts)],
                          capture_output=True, text=True, timeout=120,
                          cwd=Path(__file__).resolve().parents[2])
    assert done.returncode == 0, done.stderr[-2000:]
    cells = int(np.prod(counts))
    assert "refused:" in done.stdout and f"{cells:,} cells x 101 inputs" in done.stdout


def _peak_bytes(call) -> tuple[int, object]:
    import tracemalloc

    tracemalloc.start()
    try:
        try:
            out = call()
        except MemoryLimitError as error:
            out = error
        return tracemalloc.get_traced_memory()[1], out
    finally:
        tracemalloc.stop()


def test_abstract_plant_refuses_before_allocating():
    """1e8 cells x 101 inputs: refused at once (the old code spent 19 s and GBs first)."""
    plant = Pendulum()
    grid = UniformGrid.from_box(Box([-5.0, -5.0], [5.0, 5.0]), [0.001, 0.001])
    assert grid.num_cells > 10**8
    inputs = UniformGrid.from_box(plant.input_box, [0.1])
    peak, error = _peak_bytes(lambda: abstract_plant(
        plant, grid, inputs, PlantAbstractionOptions(AbstractionOptions(tau=0.01))))
    assert isinstance(error, MemoryLimitError), error
    assert "100,020,001 cells x 101 inputs" in str(error)
    assert peak < REFUSAL_ALLOCATION_BYTES
    mask = np.zeros(grid.num_cells, dtype=bool)  # the caller's own mask: only it is big
    mask[:10**7] = True
    peak, error = _peak_bytes(lambda: compute_abstraction(
        line_field, grid, np.zeros((101, 2)), GrowthBound(matrix=lambda u, box: np.zeros((2, 2))),
        AbstractionOptions(tau=0.1, memory_limit_bytes=2**30), domain=mask))
    assert isinstance(error, MemoryLimitError) and peak < REFUSAL_ALLOCATION_BYTES


@pytest.mark.parametrize("n, counts, chunk, invariant", [
    (1, [4000], 4096, ()), (2, [60, 70], 4096, ()), (3, [16, 18, 20], 4096, ()),
    (4, [8, 9, 10, 11], 4096, ()), (5, [5, 6, 7, 6, 5], 4096, ()),
    (3, [40, 40, 30], 1 << 16, ()),       # the stored relation dominates
    (3, [40, 40, 30], 1 << 16, (0, 1)),   # the translation-invariance shortcut
])
@pytest.mark.slow
def test_the_estimate_bounds_the_measured_peak(n, counts, chunk, invariant):
    """tracemalloc's peak of compute_abstraction lies below the estimate, and not far below."""

    grid = UniformGrid(np.zeros(n), np.full(n, 0.1), counts, (False,) * n)
    inputs = UniformGrid.from_box(Box(-np.ones(n), np.ones(n)), [1.0] * n).centers()[:9]
    rng = np.random.default_rng(n)
    domain = rng.uniform(size=grid.num_cells) < 0.8
    avoid = rng.uniform(size=grid.num_cells) < 0.05
    drift = np.where(np.isin(np.arange(n), invariant), 0.0, -0.1)
    growth = GrowthBound(matrix=lambda u, box: np.diag(drift),
                         disturbance_bound=np.full(n, 0.01))

    def field(X, U):
        return drift * X + 0.3 * U

    for inter_sample in (False, True):
        options = AbstractionOptions(tau=0.3, chunk_pairs=chunk, inter_sample=inter_sample)
        problem = _Problem.of(field, grid, inputs, growth, options, domain, avoid, invariant)
        D, counts_w = problem.domain.count, problem.window[1] - problem.window[0] + 1
        free = [j for j in range(n) if j not in invariant]
        estimate = abstraction_bytes(
            D, inputs.shape[0], n, int(np.prod(counts_w)), index_itemsize=4, domain_table=True,
            avoid_table=inter_sample, chunk_pairs=chunk, inter_sample=inter_sample,
            classes=int(np.prod(counts_w[free])) if invariant else 0, periodic=grid.periodic,
            window_counts=counts_w, substeps=10)
        peak, result = _peak_bytes(lambda o=options: compute_abstraction(
            field, grid, inputs, growth, o, domain=domain, avoid=avoid, invariant_dims=invariant))
        assert not isinstance(result, Exception)
        assert peak <= estimate, (n, inter_sample, peak, estimate)
        assert estimate <= 4 * peak + 2**20, (n, inter_sample, peak, estimate)


# -- validation ---------------------------------------------------------------------------------

@pytest.mark.parametrize("field, value, error, match", [
    ("tau", float("inf"), "ParameterError", "tau must be a finite"),
    ("tau", float("nan"), "ParameterError", "tau must be a finite"),
    ("tau", "0.1", "ParameterTypeError", "tau must be a real number"),
    ("substeps", 2.7, "ParameterTypeError", "substeps must be an integer"),
    ("chunk_pairs", 0, "ParameterError", "chunk_pairs must be >= 1"),
    ("memory_limit_bytes", -1, "ParameterError", "memory_limit_bytes must be >= 1"),
    ("measurement_error", [np.nan], "ParameterError", "measurement_error must not contain"),
    ("measurement_error", [-1.0], "ParameterError", "measurement_error must be"),
    ("inter_sample", "yes", "ParameterTypeError", "inter_sample must be a bool"),
])
def test_abstraction_options_are_validated(field, value, error, match):
    arguments = {"tau": 0.1, field: value}
    with pytest.raises(getattr(errors, error), match=match):
        AbstractionOptions(**arguments)


def test_nan_inputs_and_bad_masks_are_refused():
    grid = UniformGrid.from_box(Box([0.0], [1.0]), [0.1])
    growth = GrowthBound(matrix=lambda u, box: np.zeros((1, 1)))
    with pytest.raises(ParameterError, match="inputs must not contain NaN"):
        compute_abstraction(line_field, grid, np.array([[np.nan]]), growth,
                            AbstractionOptions(tau=0.1))
    with pytest.raises(ParameterError, match="cell index"):
        compute_abstraction(line_field, grid, np.array([[1.0]]), growth,
                            AbstractionOptions(tau=0.1), domain=np.array([3, 11]))
    with pytest.raises(ParameterError, match="inter_sample=True needs a growth-bound matrix"):
        compute_abstraction(line_field, grid, np.array([[1.0]]),
                            GrowthBound(radius_post=lambda r, u: r),
                            AbstractionOptions(tau=0.1, inter_sample=True))
    with pytest.raises(ParameterError, match="disturbance_bound must not contain"):
        PlantAbstractionOptions(AbstractionOptions(tau=0.1), disturbance_bound=[np.inf, 0.0])


def test_a_domain_given_as_indices_gives_the_same_relation_as_its_mask():
    plant = Pendulum(input_limit=4.0)
    grid = UniformGrid.from_box(Box([2.8, -0.5], [3.3, 0.5]), [0.01, 0.05])
    inputs = UniformGrid.from_box(plant.input_box, [2.0])
    rng = np.random.default_rng(9)
    mask = rng.uniform(size=grid.num_cells) < 0.7
    options = PlantAbstractionOptions(AbstractionOptions(tau=0.02), disturbance_bound=[0.05] * 2)
    by_mask = abstract_plant(plant, grid, inputs, options, domain=mask)
    by_index = abstract_plant(plant, grid, inputs, options, domain=np.flatnonzero(mask)[::-1])
    np.testing.assert_array_equal(by_mask.domain_cells, by_index.domain_cells)
    np.testing.assert_array_equal(by_mask.post_extent, by_index.post_extent)
    np.testing.assert_array_equal(by_mask.post_offset, by_index.post_offset)
    assert by_mask.domain_cells.dtype == np.int32 and by_mask.plant_identity["plant"] == "pendulum"


# -- between samples ----------------------------------------------------------------------------

def test_between_samples_empties_pairs_that_cross_an_avoid_cell_or_leave_the_domain():
    """x' = u: a post 5 cells ahead jumps the avoid cell between samples; a notch in the domain."""
    grid = UniformGrid.from_box(Box([0.0], [4.0]), [0.1])
    growth = GrowthBound(matrix=lambda u, box: np.zeros((1, 1)))
    avoid = np.zeros(grid.num_cells, dtype=bool)
    avoid[20] = True
    domain = np.ones(grid.num_cells, dtype=bool)
    domain[30] = False
    results = [compute_abstraction(line_field, grid, np.array([[1.0]]), growth,
                                   AbstractionOptions(tau=0.5, inter_sample=inter),
                                   avoid=avoid, domain=domain) for inter in (False, True)]
    local = {int(c): i for i, c in enumerate(results[0].domain_cells)}
    # From 17 the post is {21, 22, 23}: valid at the samples, but x(t) passes cell 20.
    assert results[0].post_cells(local[17], 0).tolist() == [21, 22, 23]
    assert results[1].post_cells(local[17], 0).tolist() == []
    assert results[1].post_cells(local[12], 0).tolist() == [16, 17, 18]  # short of cell 20
    # From 27 the post {31, 32, 33} is in the domain, but x(t) crosses the hole at 30.
    assert results[0].post_cells(local[27], 0).tolist() == [31, 32, 33]
    assert results[1].post_cells(local[27], 0).tolist() == []
    assert results[1].inter_sample and not results[0].inter_sample


def test_translation_invariance_agrees_with_the_generic_path_between_samples():
    plant = Unicycle()
    grid = UniformGrid.from_box(Box([-0.2, -0.2, 1.3], [0.2, 0.2, 1.8]), [0.05, 0.05, 0.05])
    input_grid = UniformGrid.from_box(plant.input_box, [1.2, 1.2])
    avoid = grid.cells_meeting(Box([0.05, -0.2, 1.3], [0.07, 0.0, 1.8]))
    results = []
    for shortcut in (True, False):
        options = PlantAbstractionOptions(AbstractionOptions(
            tau=0.1, use_translation_invariance=shortcut, inter_sample=True),
            growth_box=Box([-1, -1, 1], [1, 1, 2]), disturbance_bound=[0.0, 0.02, 0.02])
        results.append(abstract_plant(plant, grid, input_grid, options, avoid=avoid))
    np.testing.assert_array_equal(results[0].post_offset, results[1].post_offset)
    np.testing.assert_array_equal(results[0].post_extent, results[1].post_extent)
    plain = abstract_plant(plant, grid, input_grid, PlantAbstractionOptions(
        AbstractionOptions(tau=0.1), growth_box=Box([-1, -1, 1], [1, 1, 2]),
        disturbance_bound=[0.0, 0.02, 0.02]), avoid=avoid)
    assert results[0].num_transitions < plain.num_transitions
