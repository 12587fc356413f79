"""UniformGrid: SCOTS's grid-point alignment, index <-> point, overflow, periodic, crop, errors."""

import numpy as np
import pytest

from systems.abcd.grid import OVERFLOW, UniformGrid
from systems.box import Box
from systems.errors import DimensionError, ParameterError, ParameterTypeError


def test_scots_vehicle_grid_has_scots_counts():
    grid = UniformGrid.from_box(Box([0, 0, -3.5], [10, 10, 3.5]), [0.2, 0.2, 0.2])
    assert grid.counts.tolist() == [51, 51, 35]
    assert grid.num_cells == 91035
    np.testing.assert_allclose(grid.origin, [0.0, 0.0, -3.4])
    inputs = UniformGrid.from_box(Box([-1, -1], [1, 1]), [0.3, 0.3])
    assert inputs.num_cells == 49
    np.testing.assert_allclose(np.unique(inputs.centers()[:, 0]),
                               np.arange(-3, 4) * 0.3, atol=1e-12)


def test_point_index_round_trip_and_dimension_zero_fastest():
    grid = UniformGrid.from_box(Box([0, 0], [1, 2]), [0.5, 0.5])
    assert grid.counts.tolist() == [3, 5]
    centers = grid.centers()
    np.testing.assert_allclose(centers[1], [0.5, 0.0])  # dimension 0 fastest
    np.testing.assert_array_equal(grid.point_to_flat(centers), np.arange(grid.num_cells))
    rng = np.random.default_rng(1)
    jitter = rng.uniform(-0.249, 0.249, size=centers.shape)
    np.testing.assert_array_equal(grid.point_to_flat(centers + jitter), np.arange(15))


def test_points_outside_map_to_overflow():
    grid = UniformGrid.from_box(Box([0.0], [1.0]), [0.1])
    flat = grid.point_to_flat(np.array([[-0.06], [1.06], [np.nan], [0.5]]))
    assert flat.tolist() == [OVERFLOW, OVERFLOW, OVERFLOW, 5]


def test_periodic_dimension_wraps():
    grid = UniformGrid.from_box(Box([-np.pi], [np.pi]), [2 * np.pi / 8], periodic=[True])
    assert grid.num_cells == 8
    a = grid.point_to_flat(np.array([[0.1]]))
    b = grid.point_to_flat(np.array([[0.1 + 2 * np.pi]]))
    assert a[0] == b[0]
    assert grid.multi_to_flat(np.array([[8]]))[0] == 0
    with pytest.raises(ParameterError, match="multiple of eta"):
        UniformGrid.from_box(Box([0.0], [1.0]), [0.3], periodic=[True])


def test_a_huge_periodic_coordinate_wraps_to_its_cell():
    grid = UniformGrid.from_counts(Box([0.0], [6.0]), [6], periodic=[True])  # eta = 1
    points = np.array([[1e300], [-1e300], [2.0**70], [-2.5]])
    # 1e300 and 2^70 are whole numbers of cells: their remainders mod 6, exactly.
    expected = [int(1e300) % 6, int(-1e300) % 6, 2**70 % 6, 3]
    assert grid.point_to_flat(points).tolist() == expected


def test_cells_inside_and_meeting_a_box():
    grid = UniformGrid.from_box(Box([0.0], [1.0]), [0.1])
    inside = grid.cells_inside(Box([0.25], [0.55]))
    meeting = grid.cells_meeting(Box([0.25], [0.55]))
    assert np.flatnonzero(inside).tolist() == [3, 4, 5]
    assert np.flatnonzero(meeting).tolist() == [2, 3, 4, 5, 6]


def test_crop_keeps_the_same_cells():
    grid = UniformGrid.from_box(Box([0, 0], [1, 1]), [0.1, 0.1])
    sub = grid.crop([2, 3], [5, 7])
    assert sub.counts.tolist() == [4, 5]
    np.testing.assert_allclose(sub.centers([0])[0], grid.centers(grid.multi_to_flat([[2, 3]]))[0])


def test_bad_input_is_named():
    with pytest.raises(ParameterError, match="eta must be > 0"):
        UniformGrid.from_box(Box([0.0], [1.0]), [0.0])
    with pytest.raises(ParameterError, match="inverted"):
        Box([1.0], [0.0])
    with pytest.raises(DimensionError):
        UniformGrid.from_box(Box([0.0, 0.0], [1.0, 1.0]), [0.1])
    with pytest.raises(ParameterError, match="holds no multiple"):
        UniformGrid.from_box(Box([0.01], [0.02]), [0.1])
    with pytest.raises(ParameterError, match="int64 flat indices cannot address"):
        UniformGrid.from_box(Box([0] * 5, [1] * 5), [1e-4] * 5)
    for bare in (np.nan, np.inf):
        with pytest.raises(ParameterError, match="from_box: eta must not be NaN or inf"):
            UniformGrid.from_box(Box([0.0], [1.0]), bare)


def test_index_dtypes_follow_the_grid_size():
    small = UniformGrid(np.zeros(2), np.ones(2), [1000, 1000], (False, False))
    assert small.index_dtype is np.int32 and small.multi_index_dtype is np.int32
    huge = UniformGrid(np.zeros(3), np.ones(3), [2**16 + 7, 2**15 + 1, 5], (False,) * 3)
    assert huge.num_cells > 2**31 and huge.index_dtype is np.int64
    assert int(huge.strides[-1]) == (2**16 + 7) * (2**15 + 1)
    far = np.array([[2**16 + 6, 2**15, 4]])
    flat = huge.multi_to_flat(far)
    assert flat[0] == huge.num_cells - 1 and flat.dtype == np.int64
    np.testing.assert_array_equal(huge.flat_to_multi(flat), far)
    point = huge.centers(flat)
    assert huge.point_to_flat(point)[0] == huge.num_cells - 1
    long_axis = UniformGrid(np.zeros(1), np.ones(1), [2**40], (False,))
    assert long_axis.multi_index_dtype is np.int64


def test_grid_construction_validates_every_field():
    with pytest.raises(ParameterError, match="origin must not contain"):
        UniformGrid([np.nan], [0.1], [3], (False,))
    with pytest.raises(ParameterError, match="counts must be integers"):
        UniformGrid([0.0], [0.1], [2.7], (False,))
    with pytest.raises(DimensionError, match="at least one dimension"):
        UniformGrid([], [], [], ())
    with pytest.raises(ParameterError, match="eta must not contain"):
        UniformGrid.from_box(Box([0.0], [1.0]), [np.inf])
    with pytest.raises(ParameterTypeError, match="eta must be an array of real numbers"):
        UniformGrid.from_box(Box([0.0], [1.0]), "fine")
    with pytest.raises(ParameterError, match="must be bounded"):
        UniformGrid.from_box(Box([0.0], [np.inf]), [0.1])
    with pytest.raises(ParameterError, match="alone would have"):
        UniformGrid.from_box(Box([0.0], [1.0]), [1e-20])


def test_from_box_counts_follow_the_alignment_and_the_docstring_says_so():
    """eta = width / 19 gives 20 points only when the lower bound is a multiple of eta."""
    box = Box([0.05], [1.05])
    assert UniformGrid.from_box(box, [1.0 / 19]).counts.tolist() == [19]
    assert UniformGrid.from_box(Box([0.0], [1.0]), [1.0 / 19]).counts.tolist() == [20]
    doc = UniformGrid.from_box.__doc__
    assert "multiples of eta" in doc and "from_counts" in doc and "counts" in doc


@pytest.mark.parametrize("counts", [[20], [17, 16], [3, 2, 4, 2, 3, 2]])
def test_from_counts_gives_exactly_the_counts_asked_and_tiles_the_box(counts):
    lower = np.linspace(-0.37, 0.05, len(counts))
    box = Box(lower, lower + np.linspace(1.0, 2.3, len(counts)))
    grid = UniformGrid.from_counts(box, counts)
    assert grid.counts.tolist() == counts and grid.num_cells == int(np.prod(counts))
    np.testing.assert_allclose(grid.covered_box.lower, box.lower, atol=1e-12)
    np.testing.assert_allclose(grid.covered_box.upper, box.upper, atol=1e-12)
    # Every cell centre maps to its own cell; the corners just inside the box are the first
    # and the last cell, just outside is outside.
    np.testing.assert_array_equal(grid.point_to_flat(grid.centers()), np.arange(grid.num_cells))
    inset = 1e-9 * (box.upper - box.lower)
    assert grid.point_to_flat((box.lower + inset)[None])[0] == 0
    assert grid.point_to_flat((box.upper - inset)[None])[0] == grid.num_cells - 1
    assert grid.point_to_flat((box.upper + inset)[None])[0] == -1
    assert grid.point_to_flat((box.lower - inset)[None])[0] == -1


def test_from_counts_periodic_and_bad_counts():
    grid = UniformGrid.from_counts(Box([-np.pi], [np.pi]), [7], periodic=[True])
    assert grid.counts.tolist() == [7] and grid.periodic == (True,)
    assert grid.point_to_flat(np.array([[np.pi]]))[0] == 0  # wraps around
    box = Box([0.0, 0.0], [1.0, 1.0])
    with pytest.raises(ParameterTypeError, match=r"counts\[1\]"):
        UniformGrid.from_counts(box, [3, 2.5])
    with pytest.raises(ParameterTypeError):
        UniformGrid.from_counts(box, [3, "4"])
    with pytest.raises(ParameterError, match=r"counts\[0\] must be >= 1"):
        UniformGrid.from_counts(box, [0, 4])
    with pytest.raises(DimensionError, match="one count per dimension"):
        UniformGrid.from_counts(box, [3])
    with pytest.raises(ParameterError, match="zero width"):
        UniformGrid.from_counts(Box([0.0, 1.0], [1.0, 1.0]), [3, 3])
    with pytest.raises(ParameterError, match="bounded"):
        UniformGrid.from_counts(Box([0.0, 0.0], [1.0, np.inf]), [3, 3])
