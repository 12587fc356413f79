r"""A controller that carries the automaton state: C2(q, x2) on the product, as plain data.

At every sample k the controller reads the state x_k, quantizes it to its cell x2_k
(Q, ``UniformGrid.point_to_flat``), advances the automaton on the cell's label,

    q_0 = delta(q_init, L(x2_0)),   q_k = delta(q_{k-1}, L(x2_k)),

and applies the input u_k = C2(q_k, x2_k) of the product synthesis
(``product_synthesis``); delta is tabulated per (q, winning cell), ``next_state``.
What it promises from a winning (q_0, x2_0) (sampled system):

- ``co_safe``: an accepting q within V(q_0, x2_0) samples, no avoided cell before;
  then the task is done: q stays accepting wherever the state goes, with status
  ``STATUS_GOAL`` and the held ``goal_input`` (which need not keep the state anywhere);
- ``buchi``: an accepting q within V samples, and again within the value of each
  accepting product state's successor, for ever; no avoided cell ever.

Only cells winning for some q are kept (a winning play never leaves them: every
successor of a winning product state is a winning product state). The controller saves
to and loads from a checked ``.npz`` (``product_controller_file``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from systems.abcd.abstraction import Abstraction
from systems.abcd.controller import (
    GUARANTEE_CONTINUOUS,
    GUARANTEE_SAMPLED,
    STATUS_ACTIVE,
    STATUS_GOAL,
    STATUS_OUTSIDE,
    Controller,
)
from systems.abcd.grid import UniformGrid
from systems.abcd.product_controller_file import (
    read_product_controller_file,
    write_product_controller_file,
)
from systems.abcd.product_synthesis import ProductSynthesisResult
from systems.abcd.specification import CONDITIONS
from systems.errors import DimensionError, ParameterError
from systems.validation import finite_array, instance_of, integer, one_of, positive_real


@dataclass(frozen=True)
class ProductController:
    """A synthesized controller over grid x automaton (module docstring).

    Attributes
    ----------
    condition : str
        ``"co_safe"`` or ``"buchi"``.
    description : str
        The specification in words.
    grid : UniformGrid
    inputs : ndarray (M, m)
    tau : float
    cells : ndarray (W,)
        Sorted flat indices of the cells winning for some automaton state.
    initial_state : int
        q_init.
    accepting : ndarray of bool (Q,)
    next_state : ndarray of int16 (Q, W)
        delta(q, L(x2)) on the kept cells.
    value : ndarray of int32 (Q, W)
        Worst-case samples to (the next) acceptance; -1 where (q, x2) loses.
    input_index : ndarray of int32 (Q, W)
        Chosen input (-1 where (q, x2) loses, and on accepting states of a co-safe task).
    goal_input : ndarray (m,)
        Held once a co-safe task is done.
    inter_sample : bool
    plant_identity : dict
    """

    condition: str
    description: str
    grid: UniformGrid
    inputs: np.ndarray
    tau: float
    cells: np.ndarray
    initial_state: int
    accepting: np.ndarray
    next_state: np.ndarray
    value: np.ndarray
    input_index: np.ndarray
    goal_input: np.ndarray
    inter_sample: bool = False
    plant_identity: dict = field(default_factory=dict)

    def __post_init__(self):
        one_of(self.condition, "ProductController.condition", CONDITIONS)
        instance_of(self.grid, "ProductController.grid", UniformGrid)
        object.__setattr__(self, "tau", positive_real(self.tau, "ProductController.tau"))
        inputs = np.atleast_2d(finite_array(self.inputs, "ProductController.inputs"))
        object.__setattr__(self, "inputs", inputs)
        object.__setattr__(self, "goal_input", finite_array(
            self.goal_input, "ProductController.goal_input", shape=(inputs.shape[1],)))
        accepting = np.asarray(self.accepting, dtype=bool).reshape(-1)
        object.__setattr__(self, "accepting", accepting)
        Q = accepting.size
        integer(self.initial_state, "ProductController.initial_state", lower=0, upper=Q - 1)
        W = np.shape(self.cells)[0] if np.ndim(self.cells) == 1 else -1
        for name in ("next_state", "value", "input_index"):
            if np.shape(getattr(self, name)) != (Q, W):
                raise DimensionError(f"ProductController.{name} has shape "
                                     f"{np.shape(getattr(self, name))}, expected {(Q, W)}")
        if W > 0 and (self.next_state.min() < 0 or self.next_state.max() >= Q):
            raise ParameterError("ProductController.next_state holds a state outside 0..Q-1")
        if not isinstance(self.plant_identity, dict):
            raise ParameterError("ProductController.plant_identity must be a dict")

    @classmethod
    def from_synthesis(cls, abstraction: Abstraction, result: ProductSynthesisResult,
                       goal_input=None) -> ProductController:
        """Keep the cells winning for some q; goal_input defaults to the smallest input."""
        instance_of(abstraction, "ProductController.from_synthesis: abstraction", Abstraction)
        instance_of(result, "ProductController.from_synthesis: result", ProductSynthesisResult)
        if result.winning.shape[1] != abstraction.num_cells:
            raise DimensionError("ProductController.from_synthesis: the result is not of this "
                                 "abstraction (cell counts differ); pass the one it was solved on")
        keep = np.flatnonzero(result.winning.any(axis=0))
        inputs = abstraction.inputs
        if goal_input is None:
            goal_input = inputs[np.argmin(np.linalg.norm(inputs, axis=1))]
        spec = result.specification
        return cls(spec.condition, spec.description, abstraction.grid, inputs.copy(),
                   abstraction.tau, abstraction.domain_cells[keep].copy(),
                   spec.automaton.initial, spec.automaton.accepting_mask(),
                   result.next_state[:, keep].astype(np.int16),
                   result.value[:, keep].astype(np.int32),
                   result.input_index[:, keep].astype(np.int32),
                   np.asarray(goal_input, dtype=float).reshape(-1), abstraction.inter_sample,
                   dict(abstraction.plant_identity))

    @property
    def num_states(self) -> int:
        return int(self.accepting.size)

    @property
    def num_winning(self) -> int:
        """Winning product states (q, x2)."""
        return int(np.count_nonzero(self.value >= 0))

    @property
    def guarantee(self) -> str:
        return GUARANTEE_CONTINUOUS if self.inter_sample else GUARANTEE_SAMPLED

    def winning_index(self, points) -> np.ndarray:
        """Position in ``cells`` of each point's cell (N,), -1 outside the kept cells."""
        flat = self.grid.point_to_flat(np.atleast_2d(points))
        if self.cells.size == 0:
            return np.full(flat.shape, -1, dtype=np.int64)
        pos = np.minimum(np.searchsorted(self.cells, flat), self.cells.size - 1)
        return np.where((flat >= 0) & (self.cells[pos] == flat), pos, -1)

    def advance(self, states, points) -> np.ndarray:
        """(N,) q_k = delta(q_{k-1}, L(x2_k)); -1 where q_{k-1} < 0 or x_k is outside.

        A completed co-safe task stays completed (its accepting q is kept wherever x goes).
        """
        pos = self.winning_index(points)
        states = np.broadcast_to(np.asarray(states, dtype=np.int64), pos.shape)
        ok = (pos >= 0) & (states >= 0)
        out = np.full(pos.shape, -1, dtype=np.int64)
        out[ok] = self.next_state[states[ok], pos[ok]]
        done = self._done(states)
        out[done] = states[done]
        return out

    def _done(self, states: np.ndarray) -> np.ndarray:
        """(N,) bool: q is an accepting state of a co-safe task."""
        if self.condition != "co_safe":
            return np.zeros(states.shape, dtype=bool)
        return (states >= 0) & self.accepting[np.maximum(states, 0)]

    def start(self, points) -> np.ndarray:
        """(N,) q_0 = delta(q_init, L(x2_0)) (-1 outside the kept cells)."""
        return self.advance(self.initial_state, points)

    def lookup(self, points, states) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(inputs (N, m), status (N,), value (N,)) at product states (q_k, x_k).

        NaN inputs and ``STATUS_OUTSIDE`` where (q, x2) loses; ``STATUS_GOAL``,
        ``goal_input`` and value 0 on an accepting q of a co-safe task (wherever x is).
        """
        pos = self.winning_index(points)
        states = np.broadcast_to(np.asarray(states, dtype=np.int64), pos.shape)
        ok = (pos >= 0) & (states >= 0)
        value = np.full(pos.shape, -1, dtype=np.int64)
        index = np.full(pos.shape, -1, dtype=np.int64)
        value[ok] = self.value[states[ok], pos[ok]]
        index[ok] = self.input_index[states[ok], pos[ok]]
        done = self._done(states)
        value[done] = 0
        index[done] = -1
        inside = value >= 0
        status = np.where(~inside, STATUS_OUTSIDE, np.where(done, STATUS_GOAL, STATUS_ACTIVE))
        u = np.full((pos.size, self.inputs.shape[1]), np.nan)
        has = inside & (index >= 0)
        u[has] = self.inputs[index[has]]
        u[inside & (index < 0)] = self.goal_input
        return u, status.astype(np.int64), value

    def check_plant(self, plant, allow_identity_mismatch: bool = False) -> tuple[str, ...]:
        """Refuse a plant this controller was not made for (as ``Controller.check_plant``)."""
        return Controller.check_plant(self, plant, allow_identity_mismatch)

    # -- persistence --------------------------------------------------------------

    def save(self, path: str | Path) -> Path:
        """Write to ``.npz`` with kind, format version and identity
        (``product_controller_file``)."""
        return write_product_controller_file(path, vars(self))

    @classmethod
    def load(cls, path: str | Path) -> ProductController:
        """Read and check a file written by ``save`` (FileFormatError naming the field)."""
        return cls(**read_product_controller_file(path))
