r"""A table of small non-negative integers over a box of cells, dense or run-length encoded.

The box ("window") is the multi-index range ``lower .. lower + counts - 1`` of
a grid; its cells are numbered dimension 0 fastest, as the grid's flat
indices are:

.. math:: k = \sum_j (i_j - \mathrm{lower}_j) \, s_j, \qquad
          s_0 = 1, \; s_{j+1} = s_j \, \mathrm{counts}_j .

Two encodings of the same table t[0 .. K-1], each in the smallest unsigned
dtype that holds its numbers (``smallest_unsigned``):

- ``"dense"``: t itself, K entries;
- ``"runs"``: the maximal runs of equal entries, as their first positions
  (strictly increasing, the first 0) and their entries; t[k] is the entry of
  the last run that starts at or before k (a binary search).

``CellTable.encode`` measures both and keeps the smaller (or the one asked
for); ``nbytes`` is what the table holds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from systems.errors import DimensionError, ParameterError
from systems.validation import one_of

ENCODINGS = ("dense", "runs")
"""``CellTable.encoding`` values."""

CHOICES = ("smallest",) + ENCODINGS
"""What ``CellTable.encode`` may be asked for: the smaller of the two, or one of them."""

UNSIGNED = (np.uint8, np.uint16, np.uint32, np.uint64)


def smallest_unsigned(largest: int) -> type:
    """The smallest unsigned numpy dtype that holds 0 .. ``largest``."""
    for dtype in UNSIGNED:
        if int(largest) <= np.iinfo(dtype).max:
            return dtype
    raise ParameterError(f"smallest_unsigned: {largest} does not fit in 64 bits")


@dataclass(frozen=True, eq=False)
class CellTable:
    """Entries t[k] over K window cells, stored ``encoding``-wise (module docstring).

    Attributes
    ----------
    encoding : str
        ``"dense"`` or ``"runs"``.
    size : int
        K, the cells of the window.
    starts : ndarray (R,)
        First position of each run (``"runs"``; empty for ``"dense"``).
    entries : ndarray (K,) or (R,)
        The table (``"dense"``) or each run's entry (``"runs"``).
    """

    encoding: str
    size: int
    starts: np.ndarray
    entries: np.ndarray

    def __post_init__(self):
        one_of(self.encoding, "CellTable.encoding", ENCODINGS)
        if self.encoding == "dense" and self.entries.shape != (self.size,):
            raise DimensionError(f"CellTable: a dense table has {self.size} entries, got "
                                 f"shape {self.entries.shape}")
        if self.encoding == "runs" and (self.starts.shape != self.entries.shape
                                        or self.starts.ndim != 1):
            raise DimensionError("CellTable: runs need one start per entry")

    @classmethod
    def encode(cls, table, encoding: str = "smallest") -> CellTable:
        """Encode ``table`` (K,) of integers >= 0; ``encoding`` one of ``CHOICES``."""
        one_of(encoding, "CellTable.encode: encoding", CHOICES)
        table = np.asarray(table).reshape(-1)
        if table.size and (table.dtype.kind not in "iu" or table.min() < 0):
            raise ParameterError("CellTable.encode: entries must be integers >= 0")
        dtype = smallest_unsigned(int(table.max()) if table.size else 0)
        dense = cls("dense", table.size, np.zeros(0, dtype=np.uint8), table.astype(dtype))
        if encoding == "dense":
            return dense
        change = np.flatnonzero(np.diff(table.astype(np.int64)) != 0) + 1
        starts = np.concatenate([[0], change]) if table.size else np.zeros(0, dtype=np.int64)
        runs = cls("runs", table.size,
                   starts.astype(smallest_unsigned(max(table.size - 1, 0))),
                   table[starts].astype(dtype))
        if encoding == "runs":
            return runs
        return runs if runs.nbytes < dense.nbytes else dense

    @property
    def nbytes(self) -> int:
        return int(self.starts.nbytes + self.entries.nbytes)

    @property
    def num_runs(self) -> int:
        """Runs of equal entries (``"runs"``), or K (``"dense"``)."""
        return int(self.entries.size)

    def lookup(self, positions) -> np.ndarray:
        """t[k] (int64) at window positions k (N,) in [0, size)."""
        k = np.asarray(positions, dtype=np.int64)
        if self.encoding == "dense":
            return self.entries[k].astype(np.int64)
        run = np.searchsorted(self.starts.astype(np.int64), k, side="right") - 1
        return self.entries[run].astype(np.int64)

    def decode(self) -> np.ndarray:
        """The whole table (K,) as int64."""
        if self.encoding == "dense":
            return self.entries.astype(np.int64)
        lengths = np.diff(np.append(self.starts.astype(np.int64), self.size))
        return np.repeat(self.entries.astype(np.int64), lengths)

    def as_arrays(self, prefix: str) -> dict[str, np.ndarray]:
        """Plain arrays for ``.npz`` storage."""
        return {f"{prefix}_encoding": np.array(self.encoding), f"{prefix}_size": np.array(
            self.size), f"{prefix}_starts": self.starts, f"{prefix}_entries": self.entries}
