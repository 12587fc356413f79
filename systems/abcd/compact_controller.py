r"""The determinized controller stored compactly: an input symbol and a value per window cell.

``CompactController.from_controller`` determinizes a ``Controller``
(``determinize``: one input per winning cell by ``determinize.RULE``) and
keeps two tables over the window of the winning cells (the smallest
multi-index box that holds them, ``cell_table``):

- the symbol of each cell: ``SYMBOL_NONE`` (0, not winning: no input),
  ``SYMBOL_GOAL`` (1, a reach goal cell: ``goal_input``) or 2 + j (input j);
- the value V of each cell (worst-case samples to the goal; 0 off the winning
  domain, where the symbol says there is none),

each in the smallest unsigned dtype that holds it, dense or run-length
encoded, whichever is smaller (``CellTable.encode``). ``sizes`` reports the
bytes of the list form (the ``Controller``'s arrays as its file stores them),
the dense window tables and the encoded ones.

The lookup is the controller's C1 = C2 o Q (Theorem 4.1.1): a state is
quantized to its cell (``UniformGrid.point_to_multi``), the cell's window
position read from the tables; states outside the grid, outside the window
or on a symbol-0 cell get status ``STATUS_OUTSIDE`` and no input (NaN).
``to_controller`` decodes it back to the deterministic ``Controller``, so
``verify_controller`` and the Drake closed loops run on exactly what is stored.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from systems.abcd.abstraction import Abstraction
from systems.abcd.cell_table import CellTable
from systems.abcd.compact_controller_file import (
    read_compact_controller_file,
    write_compact_controller_file,
)
from systems.abcd.controller import STATUS_ACTIVE, STATUS_GOAL, STATUS_OUTSIDE, Controller
from systems.abcd.determinize import RULE, determinize
from systems.abcd.grid import UniformGrid
from systems.errors import DimensionError
from systems.validation import instance_of

SYMBOL_NONE = 0
"""Symbol of a cell with no input (not winning)."""

SYMBOL_GOAL = 1
"""Symbol of a reach goal cell: the goal input is applied."""

SYMBOL_FIRST_INPUT = 2
"""Symbol of input 0; input j has symbol j + 2."""


@dataclass(frozen=True, eq=False)
class CompactController:
    """A deterministic controller as two encoded tables over a window of cells.

    Attributes
    ----------
    specification : str
    grid : UniformGrid
    inputs : ndarray (M, m)
    tau : float
    goal_input : ndarray (m,)
    window_lower : ndarray of int64 (n,)
        Multi-index of the window's first cell.
    window_counts : ndarray of int64 (n,)
        Cells of the window per dimension.
    symbols : CellTable
        Per window cell: 0 no input, 1 goal input, 2 + j input j.
    values : CellTable
        Per window cell: V (0 where the symbol is 0).
    inter_sample : bool
    plant_identity : dict
    rule : str
        How the inputs were chosen (``determinize.RULE``).
    """

    specification: str
    grid: UniformGrid
    inputs: np.ndarray
    tau: float
    goal_input: np.ndarray
    window_lower: np.ndarray
    window_counts: np.ndarray
    symbols: CellTable
    values: CellTable
    inter_sample: bool = False
    plant_identity: dict = field(default_factory=dict)
    rule: str = RULE

    def __post_init__(self):
        instance_of(self.grid, "CompactController.grid", UniformGrid)
        n = self.grid.dim
        for name in ("window_lower", "window_counts"):
            value = np.asarray(getattr(self, name), dtype=np.int64).reshape(-1)
            if value.shape != (n,):
                raise DimensionError(f"CompactController.{name} has shape {value.shape}, "
                                     f"expected ({n},)")
            object.__setattr__(self, name, value)
        size = int(np.prod(self.window_counts))
        for name in ("symbols", "values"):
            table = instance_of(getattr(self, name), f"CompactController.{name}", CellTable)
            if table.size != size:
                raise DimensionError(f"CompactController.{name} covers {table.size} cells, the "
                                     f"window {size}")

    @classmethod
    def from_controller(cls, controller: Controller, abstraction: Abstraction | None = None,
                        encoding: str = "smallest") -> CompactController:
        """Determinize ``controller`` (with ``abstraction`` if given) and encode its tables.

        ``encoding``: ``"smallest"`` (per table, the smaller of dense and runs),
        ``"dense"`` or ``"runs"``.
        """
        instance_of(controller, "CompactController.from_controller: controller", Controller)
        single = determinize(controller, abstraction)
        grid = controller.grid
        lower, counts, position = cell_window(grid, single.cells)
        symbol = np.zeros(int(np.prod(counts)), dtype=np.int64)
        symbol[position] = np.where(single.input_index >= 0,
                                    single.input_index.astype(np.int64) + SYMBOL_FIRST_INPUT,
                                    SYMBOL_GOAL)
        value = np.zeros_like(symbol)
        value[position] = single.value
        return cls(single.specification, grid, single.inputs, single.tau, single.goal_input,
                   lower, counts, CellTable.encode(symbol, encoding),
                   CellTable.encode(value, encoding), single.inter_sample,
                   dict(single.plant_identity))

    @property
    def window_size(self) -> int:
        return int(self.symbols.size)

    def window_position(self, points) -> np.ndarray:
        """Window position of each point's cell (N,); -1 outside the grid or the window."""
        return window_positions(self.grid, self.window_lower, self.window_counts, points)

    def lookup(self, points) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(inputs (N, m), status (N,), value (N,)) as ``Controller.lookup``; NaN inputs outside."""
        position = self.window_position(points)
        inside = position >= 0
        symbol = np.where(inside, self.symbols.lookup(np.maximum(position, 0)), SYMBOL_NONE)
        value = np.where(symbol != SYMBOL_NONE, self.values.lookup(np.maximum(position, 0)), -1)
        goal = (symbol != SYMBOL_NONE) & (value == 0) & (self.specification != "safe")
        status = np.where(symbol == SYMBOL_NONE, STATUS_OUTSIDE,
                          np.where(goal, STATUS_GOAL, STATUS_ACTIVE)).astype(np.int64)
        u = np.full((position.size, self.inputs.shape[1]), np.nan)
        has_input = symbol >= SYMBOL_FIRST_INPUT
        u[has_input] = self.inputs[symbol[has_input] - SYMBOL_FIRST_INPUT]
        u[symbol == SYMBOL_GOAL] = self.goal_input
        return u, status, value

    def to_controller(self) -> Controller:
        """The deterministic ``Controller`` the tables encode (cells sorted, one-hot allowed)."""
        symbol = self.symbols.decode()
        position = np.flatnonzero(symbol != SYMBOL_NONE)
        cells = window_cells(self.grid, self.window_lower, self.window_counts, position)
        index = (symbol[position] - SYMBOL_FIRST_INPUT).astype(np.int32)
        index[index < 0] = -1
        allowed = np.zeros((position.size, self.inputs.shape[0]), dtype=bool)
        rows = np.flatnonzero(index >= 0)
        allowed[rows, index[rows]] = True
        value = self.values.lookup(position).astype(np.int32)
        return Controller(self.specification, self.grid, self.inputs, self.tau, cells, value,
                          index, allowed, self.goal_input, self.inter_sample,
                          dict(self.plant_identity))

    @property
    def nbytes(self) -> int:
        """Bytes of the two encoded tables."""
        return self.symbols.nbytes + self.values.nbytes

    def sizes(self, controller: Controller | None = None) -> dict:
        """Bytes of the list form, the dense window tables and the encoded tables.

        ``list_bytes`` is what a ``Controller`` file stores per cell (flat
        index, value and input index as int32 or int64, the allowed inputs
        bit-packed) for ``controller`` (default: the decoded one).
        """
        controller = self.to_controller() if controller is None else controller
        W, M = controller.num_winning, controller.inputs.shape[0]
        listed = (controller.cells.nbytes + controller.value.nbytes
                  + controller.input_index.nbytes + W * ((M + 7) // 8))
        dense = self.window_size * (self.symbols.entries.dtype.itemsize
                                    + self.values.entries.dtype.itemsize)
        return {"winning_cells": W, "window_cells": self.window_size, "list_bytes": int(listed),
                "dense_bytes": int(dense), "compact_bytes": self.nbytes,
                "symbol_encoding": self.symbols.encoding, "value_encoding": self.values.encoding,
                "symbol_runs": self.symbols.num_runs, "value_runs": self.values.num_runs,
                "symbol_dtype": str(self.symbols.entries.dtype),
                "value_dtype": str(self.values.entries.dtype)}

    # -- persistence --------------------------------------------------------------

    def save(self, path: str | Path) -> Path:
        """Write to ``.npz`` with kind, version and identity (``compact_controller_file``)."""
        return write_compact_controller_file(path, vars(self))

    @classmethod
    def load(cls, path: str | Path) -> CompactController:
        """Read and check a file written by ``save`` (FileFormatError naming the field)."""
        fields = read_compact_controller_file(path)
        fields["symbols"] = CellTable(**fields["symbols"])
        fields["values"] = CellTable(**fields["values"])
        return cls(**fields)


def window_strides(counts) -> np.ndarray:
    """Window-position strides (int64), dimension 0 fastest."""
    counts = np.asarray(counts, dtype=np.int64)
    return np.concatenate([[1], np.cumprod(counts[:-1])]).astype(np.int64)


def cell_window(grid: UniformGrid, cells) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lower, counts, positions): the smallest multi-index box holding ``cells`` (flat
    indices) and their positions in it (one cell at the origin when there are none)."""
    cells = np.asarray(cells, dtype=np.int64).reshape(-1)
    if cells.size:
        multi = grid.flat_to_multi(cells)
        lower, upper = multi.min(axis=0), multi.max(axis=0)
    else:
        multi = np.zeros((0, grid.dim), dtype=np.int64)
        lower = upper = np.zeros(grid.dim, dtype=np.int64)
    counts = upper - lower + 1
    return lower, counts, (multi - lower) @ window_strides(counts)


def window_positions(grid: UniformGrid, lower, counts, points) -> np.ndarray:
    """Window position of each point's cell (N,); -1 outside the grid or the window."""
    multi, inside = grid.point_to_multi(np.atleast_2d(points))
    local = multi - lower
    inside &= np.all((local >= 0) & (local < counts), axis=1)
    position = np.where(inside, np.where(inside[:, None], local, 0) @ window_strides(counts),
                        -1)
    return position.astype(np.int64)


def window_cells(grid: UniformGrid, lower, counts, positions) -> np.ndarray:
    """Flat grid indices (in ``grid.index_dtype``) of window positions (N,)."""
    positions = np.asarray(positions, dtype=np.int64).reshape(-1)
    multi = lower + positions[:, None] // window_strides(counts) % counts
    return grid.multi_to_flat(multi).astype(grid.index_dtype)
