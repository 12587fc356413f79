"""CellTable: dense and run-length encodings of the same table, in the smallest dtype."""

import numpy as np
import pytest

from systems.abcd.cell_table import CellTable, smallest_unsigned
from systems.errors import ParameterError


def test_smallest_unsigned_dtype():
    assert [smallest_unsigned(v) for v in (0, 255, 256, 65535, 65536, 2**32)] == [
        np.uint8, np.uint8, np.uint16, np.uint16, np.uint32, np.uint64]


@pytest.mark.parametrize("seed", range(4))
def test_both_encodings_decode_and_look_up_the_table(seed):
    rng = np.random.default_rng(seed)
    runs = rng.integers(1, 40, size=50)
    table = np.repeat(rng.integers(0, [3, 300, 70000, 2][seed], size=50), runs)
    dense, coded = CellTable.encode(table, "dense"), CellTable.encode(table, "runs")
    positions = rng.integers(0, table.size, size=500)
    for t in (dense, coded):
        np.testing.assert_array_equal(t.decode(), table)
        np.testing.assert_array_equal(t.lookup(positions), table[positions])
        assert t.entries.dtype == smallest_unsigned(table.max())
    assert coded.num_runs == 1 + np.count_nonzero(np.diff(table))
    assert coded.nbytes == coded.starts.nbytes + coded.entries.nbytes
    assert dense.nbytes == table.size * dense.entries.itemsize
    best = CellTable.encode(table)
    assert best.nbytes == min(dense.nbytes, coded.nbytes)


def test_runs_lose_on_a_table_without_runs():
    table = np.arange(1000) % 7
    assert CellTable.encode(table).encoding == "dense"
    assert CellTable.encode(np.zeros(1000, dtype=int)).encoding == "runs"
    with pytest.raises(ParameterError, match="integers >= 0"):
        CellTable.encode(np.array([1, -1]))
