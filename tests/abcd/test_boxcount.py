"""Summed-area counts against brute force, with the dtypes that once wrapped silently."""

import numpy as np
import pytest

from systems.abcd.boxcount import BoxCounter, dilate, table_dtype
from systems.abcd.grid import UniformGrid


def _grid(counts, periodic=None):
    n = len(counts)
    return UniformGrid(np.zeros(n), np.ones(n), counts,
                       tuple(periodic) if periodic is not None else (False,) * n)


def _brute(indicator, grid, lower, extent):
    """Cells of the indicator in the box, periodic dimensions wrapped (independent of tables)."""
    a = indicator.reshape(grid.shape)
    axes = []
    for j in range(grid.dim):
        idx = np.arange(lower[j], lower[j] + extent[j])
        axes.append(idx % grid.counts[j] if grid.periodic[j] else idx)
    sub = a[np.ix_(*[axes[j] for j in range(grid.dim - 1, -1, -1)])]
    return int(sub.sum())


@pytest.mark.parametrize("counts, periodic", [
    ([89, 19, 29, 5], None),  # the reported 4-D grid's strides 1, 89, 1691, 49039
    ([300, 250, 3], None),    # a table stride of 75,851 > 2^16: the uint16 product overflowed
    ([7, 40], [True, False]),
    ([5, 4, 3, 2, 3], [False, True, False, False, True]),
])
def test_counts_match_brute_force_with_uint16_extents(counts, periodic):
    grid = _grid(counts, periodic)
    rng = np.random.default_rng(len(counts))
    indicator = rng.uniform(size=grid.num_cells) < 0.3
    counter = BoxCounter(grid, indicator, grid.counts)
    lower = np.array([rng.integers(0, c, size=200) for c in counts]).T
    extent = np.array([rng.integers(1, min(c, 4) + 1, size=200) for c in counts]).T
    for j, p in enumerate(grid.periodic):  # keep non-periodic boxes inside the grid
        if not p:
            lower[:, j] = np.minimum(lower[:, j], counts[j] - extent[:, j])
    expected = [_brute(indicator, grid, lo, e) for lo, e in zip(lower, extent, strict=True)]
    got = counter.count(lower.astype(np.int64), extent.astype(np.uint16))
    np.testing.assert_array_equal(got, expected)
    # count_posts: the same boxes as source + offset (int16) and extent (uint16), shaped (C, M, n)
    source = lower[:, None, :].repeat(2, axis=1)[:, 0, :]
    offset = np.zeros((200, 1, grid.dim), dtype=np.int16)
    posts = counter.count_posts(source, offset, extent[:, None, :].astype(np.uint16), grid.counts,
                                grid.periodic)
    np.testing.assert_array_equal(posts[:, 0], expected)


def test_windowed_table_and_out_of_window_queries_are_refused():
    grid = _grid([60, 50, 40])
    rng = np.random.default_rng(3)
    indicator = rng.uniform(size=grid.num_cells) < 0.5
    window = (np.array([10, 5, 7]), np.array([30, 40, 20]))
    counter = BoxCounter(grid, indicator, window=window)
    lower = np.array([[12, 6, 8], [20, 30, 15]])
    extent = np.array([[3, 4, 2], [5, 2, 3]])
    expected = [_brute(indicator, grid, lo, e) for lo, e in zip(lower, extent, strict=True)]
    np.testing.assert_array_equal(counter.count(lower, extent), expected)
    with pytest.raises(IndexError, match="outside"):
        counter.count(np.array([[0, 0, 0]]), np.array([[1, 1, 1]]))


def test_table_dtype_follows_the_table_size():
    assert table_dtype(2**31 - 1) is np.int32
    assert table_dtype(2**31) is np.int64


def test_dilation_matches_brute_force():
    rng = np.random.default_rng(4)
    counts = np.array([9, 7])
    mask = rng.uniform(size=(7, 9)) < 0.1
    grown = dilate(counts, (True, False), mask, np.array([1, 0]), np.array([2, 1]))
    for y in range(7):
        for x in range(9):
            near = [mask[yy, xx % 9] for yy in range(y, y + 2) for xx in range(x - 1, x + 3)
                    if 0 <= yy < 7]
            assert grown[y, x] == any(near)
