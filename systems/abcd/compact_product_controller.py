r"""An automaton-carrying controller stored compactly: label classes, the automaton, tables.

``CompactProductController.from_controller`` takes a ``ProductController``
(determinized by ``determinize.determinize_product`` when the abstraction is
given) and keeps, over the window of its cells (``compact_controller.cell_window``,
K cells):

- ``classes`` (K,): 0 off the kept cells, else 1 + the cell's label class. Two
  cells are in one class when the automaton moves alike on them,
  delta(q, L(x)) equal for every q; so the automaton is the small table
- ``transitions`` (C, Q): delta of class c from state q;
- ``symbols`` and ``values`` (Q K,): the input symbol (0 where (q, x) loses, 1 the
  goal input, 2 + j input j) and the value V(q, x) of each product state, at
  position q K + k: the Q per-state tables one after the other, so one
  ``CellTable`` (dense or run-length, in the smallest dtype) holds them all.

``start``, ``advance`` and ``lookup`` answer as ``ProductController``'s
(q_0 = delta(q_init, L(x_0)), q_k = delta(q_{k-1}, L(x_k)), -1 once lost; a
completed co-safe task stays done: status ``STATUS_GOAL`` and the goal input
wherever x is); ``to_controller`` decodes the tables back.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from systems.abcd.abstraction import Abstraction
from systems.abcd.cell_table import CellTable, smallest_unsigned
from systems.abcd.compact_controller import (
    SYMBOL_FIRST_INPUT,
    SYMBOL_GOAL,
    SYMBOL_NONE,
    cell_window,
    window_cells,
    window_positions,
)
from systems.abcd.compact_product_controller_file import (
    read_compact_product_controller_file,
    write_compact_product_controller_file,
)
from systems.abcd.controller import STATUS_ACTIVE, STATUS_GOAL, STATUS_OUTSIDE
from systems.abcd.determinize import RULE, determinize_product
from systems.abcd.grid import UniformGrid
from systems.abcd.product_controller import ProductController
from systems.errors import DimensionError
from systems.validation import instance_of


@dataclass(frozen=True, eq=False)
class CompactProductController:
    """A ``ProductController`` as label classes, an automaton table and two encoded tables.

    Attributes
    ----------
    condition, description : str
    grid : UniformGrid
    inputs : ndarray (M, m)
    tau : float
    goal_input : ndarray (m,)
    initial_state : int
    accepting : ndarray of bool (Q,)
    window_lower, window_counts : ndarray of int64 (n,)
    classes : CellTable (K,)
    transitions : ndarray (C, Q), unsigned
    symbols, values : CellTable (Q K,)
    inter_sample : bool
    plant_identity : dict
    rule : str
    """

    condition: str
    description: str
    grid: UniformGrid
    inputs: np.ndarray
    tau: float
    goal_input: np.ndarray
    initial_state: int
    accepting: np.ndarray
    window_lower: np.ndarray
    window_counts: np.ndarray
    classes: CellTable
    transitions: np.ndarray
    symbols: CellTable
    values: CellTable
    inter_sample: bool = False
    plant_identity: dict = field(default_factory=dict)
    rule: str = RULE

    def __post_init__(self):
        instance_of(self.grid, "CompactProductController.grid", UniformGrid)
        size = int(np.prod(self.window_counts))
        Q = int(np.asarray(self.accepting).size)
        checks = (("classes", size), ("symbols", Q * size), ("values", Q * size))
        for name, cells in checks:
            table = instance_of(getattr(self, name), f"CompactProductController.{name}",
                                CellTable)
            if table.size != cells:
                raise DimensionError(f"CompactProductController.{name} covers {table.size} "
                                     f"entries, expected {cells}")
        if np.ndim(self.transitions) != 2 or np.shape(self.transitions)[1] != Q:
            raise DimensionError(f"CompactProductController.transitions has shape "
                                 f"{np.shape(self.transitions)}, expected (classes, {Q})")

    @classmethod
    def from_controller(cls, controller: ProductController,
                        abstraction: Abstraction | None = None,
                        encoding: str = "smallest") -> CompactProductController:
        """Determinize ``controller`` (with ``abstraction`` if given) and encode it."""
        instance_of(controller, "CompactProductController.from_controller: controller",
                    ProductController)
        c = determinize_product(controller, abstraction)
        lower, counts, position = cell_window(c.grid, c.cells)
        K, Q = int(np.prod(counts)), c.num_states
        columns, label_class = np.unique(c.next_state.T, axis=0, return_inverse=True)
        classes = np.zeros(K, dtype=np.int64)
        classes[position] = label_class.reshape(-1) + 1
        symbol = np.zeros(Q * K, dtype=np.int64)
        value = np.zeros(Q * K, dtype=np.int64)
        for q in range(Q):
            won = c.value[q] >= 0
            at = q * K + position[won]
            index = c.input_index[q, won].astype(np.int64)
            symbol[at] = np.where(index >= 0, index + SYMBOL_FIRST_INPUT, SYMBOL_GOAL)
            value[at] = c.value[q, won]
        transitions = columns.astype(smallest_unsigned(max(Q - 1, 0)))
        return cls(c.condition, c.description, c.grid, c.inputs, c.tau, c.goal_input,
                   int(c.initial_state), c.accepting.copy(), lower, counts,
                   CellTable.encode(classes, encoding), transitions,
                   CellTable.encode(symbol, encoding), CellTable.encode(value, encoding),
                   c.inter_sample, dict(c.plant_identity))

    @property
    def num_states(self) -> int:
        return int(self.accepting.size)

    @property
    def window_size(self) -> int:
        return int(self.classes.size)

    def kept_position(self, points) -> tuple[np.ndarray, np.ndarray]:
        """(window position, label class) of each point's cell (N,); -1, -1 off the kept cells."""
        position = window_positions(self.grid, self.window_lower, self.window_counts, points)
        label = np.where(position >= 0, self.classes.lookup(np.maximum(position, 0)), 0) - 1
        return np.where(label >= 0, position, -1), label

    def _done(self, states: np.ndarray) -> np.ndarray:
        if self.condition != "co_safe":
            return np.zeros(states.shape, dtype=bool)
        return (states >= 0) & self.accepting[np.maximum(states, 0)]

    def advance(self, states, points) -> np.ndarray:
        """(N,) q_k = delta(q_{k-1}, L(x_k)); -1 where q_{k-1} < 0 or x_k is off the kept cells."""
        position, label = self.kept_position(points)
        states = np.broadcast_to(np.asarray(states, dtype=np.int64), position.shape)
        ok = (position >= 0) & (states >= 0)
        out = np.full(position.shape, -1, dtype=np.int64)
        out[ok] = self.transitions[label[ok], states[ok]]
        done = self._done(states)
        out[done] = states[done]
        return out

    def start(self, points) -> np.ndarray:
        """(N,) q_0 = delta(q_init, L(x_0)) (-1 off the kept cells)."""
        return self.advance(self.initial_state, points)

    def lookup(self, points, states) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(inputs (N, m), status (N,), value (N,)) at (q, x), as ``ProductController.lookup``."""
        position, _ = self.kept_position(points)
        states = np.broadcast_to(np.asarray(states, dtype=np.int64), position.shape)
        ok = (position >= 0) & (states >= 0)
        at = np.where(ok, states * self.window_size + position, 0)
        symbol = np.where(ok, self.symbols.lookup(at), SYMBOL_NONE)
        value = np.where(symbol != SYMBOL_NONE, self.values.lookup(at), -1)
        done = self._done(states)
        symbol[done], value[done] = SYMBOL_GOAL, 0
        status = np.where(symbol == SYMBOL_NONE, STATUS_OUTSIDE,
                          np.where(done, STATUS_GOAL, STATUS_ACTIVE)).astype(np.int64)
        u = np.full((position.size, self.inputs.shape[1]), np.nan)
        has = symbol >= SYMBOL_FIRST_INPUT
        u[has] = self.inputs[symbol[has] - SYMBOL_FIRST_INPUT]
        u[symbol == SYMBOL_GOAL] = self.goal_input
        return u, status, value

    def to_controller(self) -> ProductController:
        """The ``ProductController`` the tables encode."""
        classes = self.classes.decode()
        position = np.flatnonzero(classes > 0)
        K, Q = self.window_size, self.num_states
        symbol = self.symbols.decode().reshape(Q, K)[:, position]
        value = self.values.decode().reshape(Q, K)[:, position]
        index = np.where(symbol >= SYMBOL_FIRST_INPUT, symbol - SYMBOL_FIRST_INPUT, -1)
        next_state = self.transitions[classes[position] - 1].T
        return ProductController(
            self.condition, self.description, self.grid, self.inputs, self.tau,
            window_cells(self.grid, self.window_lower, self.window_counts, position),
            self.initial_state, self.accepting, next_state.astype(np.int16),
            np.where(symbol != SYMBOL_NONE, value, -1).astype(np.int32), index.astype(np.int32),
            self.goal_input, self.inter_sample, dict(self.plant_identity))

    @property
    def nbytes(self) -> int:
        """Bytes of the encoded tables and the automaton table."""
        return (self.classes.nbytes + self.symbols.nbytes + self.values.nbytes
                + int(self.transitions.nbytes))

    def sizes(self, controller: ProductController | None = None) -> dict:
        """Bytes of the list form (``ProductController``'s arrays), dense tables, encoded ones."""
        c = self.to_controller() if controller is None else controller
        listed = sum(int(getattr(c, name).nbytes) for name in
                     ("cells", "next_state", "value", "input_index"))
        K, Q = self.window_size, self.num_states
        dense = (K * self.classes.entries.itemsize + int(self.transitions.nbytes)
                 + Q * K * (self.symbols.entries.itemsize + self.values.entries.itemsize))
        return {"automaton_states": Q, "label_classes": int(self.transitions.shape[0]),
                "kept_cells": int(c.cells.size), "window_cells": K, "list_bytes": listed,
                "dense_bytes": int(dense), "compact_bytes": self.nbytes,
                "symbol_encoding": self.symbols.encoding, "value_encoding": self.values.encoding}

    def save(self, path: str | Path) -> Path:
        """Write to ``.npz`` (``compact_product_controller_file``)."""
        return write_compact_product_controller_file(path, vars(self))

    @classmethod
    def load(cls, path: str | Path) -> CompactProductController:
        """Read and check a file written by ``save`` (FileFormatError naming the field)."""
        fields = read_compact_product_controller_file(path)
        for name in ("classes", "symbols", "values"):
            fields[name] = CellTable(**fields[name])
        return cls(**fields)
