"""The synthesized abstract controller C2 as plain, saveable data (paper eq. 4.1.29).

Only the winning domain is kept: the sorted flat indices of the winning cells,
and per winning cell its worst-case value and chosen input (and, for safety,
every allowed input). The refined controller C1 = C2 o Q (Theorem 4.1.1)
quantizes a state to its cell (Q, ``UniformGrid.point_to_flat``) and looks the
cell up here.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from systems.abcd.abstraction import Abstraction
from systems.abcd.grid import UniformGrid
from systems.abcd.synthesis import SynthesisResult
from systems.errors import DimensionError, ParameterError

STATUS_ACTIVE = 0
"""The state is in a winning cell that needs an input."""

STATUS_GOAL = 1
"""The state is in a goal cell (value 0 of a reach controller)."""

STATUS_OUTSIDE = -1
"""The state is outside the winning domain."""


@dataclass(frozen=True)
class Controller:
    """A synthesized controller over a grid.

    Attributes
    ----------
    specification : str
        "reach", "reach_avoid" or "safe".
    grid : UniformGrid
    inputs : ndarray (M, m)
        The input alphabet.
    tau : float
        Sampling time: the input is held for tau.
    cells : ndarray of int64 (W,)
        Sorted flat indices of the winning cells.
    value : ndarray of int32 (W,)
        Worst-case steps to the goal (0 on the goal; 0 everywhere for safety).
    input_index : ndarray of int32 (W,)
        Chosen input (-1 on goal cells).
    allowed : ndarray of bool (W, M)
        Safety: every allowed input; reach: only the chosen one.
    goal_input : ndarray (m,)
        Applied on goal cells (Algorithm 5's u0).
    """

    specification: str
    grid: UniformGrid
    inputs: np.ndarray
    tau: float
    cells: np.ndarray
    value: np.ndarray
    input_index: np.ndarray
    allowed: np.ndarray
    goal_input: np.ndarray

    @classmethod
    def from_synthesis(cls, abstraction: Abstraction, result: SynthesisResult,
                       goal_input=None) -> Controller:
        """Keep the winning part of a result; goal_input defaults to the smallest input."""
        win = np.flatnonzero(result.winning)
        inputs = abstraction.inputs
        if goal_input is None:
            goal_input = inputs[np.argmin(np.linalg.norm(inputs, axis=1))]
        goal_input = np.asarray(goal_input, dtype=float).reshape(-1)
        if goal_input.shape != (inputs.shape[1],):
            raise DimensionError(f"Controller: goal_input has shape {goal_input.shape}, inputs "
                                 f"have {inputs.shape[1]} components")
        if result.allowed is not None:
            allowed = result.allowed[win].copy()
        else:
            allowed = np.zeros((win.size, inputs.shape[0]), dtype=bool)
            chosen = result.input_index[win]
            allowed[np.flatnonzero(chosen >= 0), chosen[chosen >= 0]] = True
        return cls(result.specification, abstraction.grid, inputs.copy(), abstraction.tau,
                   abstraction.domain_cells[win].copy(), result.value[win].copy(),
                   result.input_index[win].copy(), allowed, goal_input)

    @property
    def num_winning(self) -> int:
        return int(self.cells.size)

    def winning_index(self, points) -> np.ndarray:
        """Position in ``cells`` of each point's cell (N,), -1 outside the winning domain."""
        flat = self.grid.point_to_flat(np.atleast_2d(points))
        if self.cells.size == 0:
            return np.full(flat.shape, -1, dtype=np.int64)
        pos = np.minimum(np.searchsorted(self.cells, flat), self.cells.size - 1)
        return np.where((flat >= 0) & (self.cells[pos] == flat), pos, -1)

    def lookup(self, points) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(inputs (N, m), status (N,), value (N,)) for states (N, n); NaN inputs outside."""
        pos = self.winning_index(points)
        inside = pos >= 0
        index = np.where(inside, self.input_index[np.maximum(pos, 0)], -1)
        status = np.where(~inside, STATUS_OUTSIDE,
                          np.where(index < 0, STATUS_GOAL, STATUS_ACTIVE)).astype(np.int64)
        u = np.full((pos.size, self.inputs.shape[1]), np.nan)
        u[status == STATUS_ACTIVE] = self.inputs[index[status == STATUS_ACTIVE]]
        u[status == STATUS_GOAL] = self.goal_input
        value = np.where(inside, self.value[np.maximum(pos, 0)], -1)
        return u, status, value

    # -- persistence --------------------------------------------------------------

    def save(self, path: str | Path) -> Path:
        """Write to ``.npz`` (plain arrays, no pickle)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, specification=np.array(self.specification), inputs=self.inputs,
                 tau=np.array(self.tau), cells=self.cells, value=self.value,
                 input_index=self.input_index, allowed=np.packbits(self.allowed, axis=1),
                 allowed_columns=np.array(self.allowed.shape[1]), goal_input=self.goal_input,
                 **self.grid.as_arrays("grid"))
        return path if path.suffix == ".npz" else path.with_suffix(path.suffix + ".npz")

    @classmethod
    def load(cls, path: str | Path) -> Controller:
        with np.load(Path(path), allow_pickle=False) as data:
            required = ("specification", "inputs", "tau", "cells", "value", "input_index",
                        "allowed", "allowed_columns", "goal_input", "grid_origin")
            missing = [k for k in required if k not in data]
            if missing:
                raise ParameterError(f"Controller.load: {path} lacks {missing}")
            columns = int(data["allowed_columns"])
            allowed = np.unpackbits(data["allowed"], axis=1, count=columns).astype(bool)
            return cls(str(data["specification"]), UniformGrid.from_arrays(data, "grid"),
                       data["inputs"], float(data["tau"]), data["cells"], data["value"],
                       data["input_index"], allowed, data["goal_input"])
