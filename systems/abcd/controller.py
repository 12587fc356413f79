"""The synthesized abstract controller C2 as plain, saveable data (paper eq. 4.1.29).

Only the winning domain is kept: the sorted flat indices of the winning cells,
and per winning cell its worst-case value and chosen input (and, for safety,
every allowed input). The refined controller C1 = C2 o Q (Theorem 4.1.1)
quantizes a state to its cell (Q, ``UniformGrid.point_to_flat``) and looks the
cell up here.

What each specification promises from a winning cell x0 (sampled system):

- ``reach`` / ``reach_avoid``: a goal cell (value 0) within V(x0) samples
  (and, with avoid, no avoid cell before); nothing after -- on goal cells the
  held ``goal_input`` need not keep the state there;
- ``reach_stay`` / ``reach_avoid_stay``: a value-0 cell within V(x0) samples,
  and every later sample in a value-0 cell (a safety controller runs there);
- ``safe``: every sample in a winning cell.

Which times it holds at is ``Controller.guarantee``: ``"sampled"`` (only at
t = k tau; between samples the state may cross the avoid set or leave the
domain) unless the abstraction was built with
``AbstractionOptions(inter_sample=True)``, then ``"continuous"`` (also no
avoid set and no exit from the domain between samples). It follows from the
stored ``inter_sample`` flag, so a file written before the property existed
loads with the guarantee it had.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from systems.abcd.abstraction import Abstraction
from systems.abcd.controller_file import read_controller_file, write_controller_file
from systems.abcd.grid import UniformGrid
from systems.abcd.synthesis import SPECIFICATIONS, SynthesisResult
from systems.errors import DimensionError, IdentityMismatchError, ParameterError
from systems.fileformat import check_identity
from systems.validation import finite_array, instance_of, one_of, positive_real

_log = logging.getLogger(__name__)

STATUS_ACTIVE = 0
"""The state is in a winning cell that needs an input."""

STATUS_GOAL = 1
"""The state is in a goal cell (value 0 of a reach or reach-and-stay controller)."""

STATUS_OUTSIDE = -1
"""The state is outside the winning domain."""

GUARANTEE_SAMPLED = "sampled"
"""The specification holds at the samples t = k tau only."""

GUARANTEE_CONTINUOUS = "continuous"
"""The specification holds at the samples, and between them no state meets the avoid set or
leaves the domain."""

GUARANTEES = {GUARANTEE_SAMPLED: "at the samples t = k tau only",
              GUARANTEE_CONTINUOUS: "at every time (the avoid set and the domain also between "
                                    "samples)"}
"""Each guarantee and the phrase a table or report prints for it."""


@dataclass(frozen=True)
class Controller:
    """A synthesized controller over a grid.

    Attributes
    ----------
    specification : str
        One of ``synthesis.SPECIFICATIONS`` (see the module docstring).
    grid : UniformGrid
    inputs : ndarray (M, m)
        The input alphabet.
    tau : float
        Sampling time: the input is held for tau.
    cells : ndarray (W,)
        Sorted flat indices of the winning cells.
    value : ndarray of int32 (W,)
        Worst-case steps to the goal (0 on the goal; 0 everywhere for safety).
    input_index : ndarray of int32 (W,)
        Chosen input (-1 on the goal cells of a reach controller).
    allowed : ndarray of bool (W, M)
        Safety (and the kept goal of reach-and-stay): every allowed input;
        elsewhere only the chosen one.
    goal_input : ndarray (m,)
        Applied on the goal cells of a reach controller (Algorithm 5's u0).
    inter_sample : bool
        The abstraction kept the avoid set and the domain between samples too
        (read it as ``guarantee``).
    plant_identity : dict
        ``Plant.identity()`` of the plant it was made for ({} if unknown).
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
    inter_sample: bool = False
    plant_identity: dict = field(default_factory=dict)

    def __post_init__(self):
        one_of(self.specification, "Controller.specification", SPECIFICATIONS)
        instance_of(self.grid, "Controller.grid", UniformGrid)
        object.__setattr__(self, "tau", positive_real(self.tau, "Controller.tau"))
        inputs = np.atleast_2d(finite_array(self.inputs, "Controller.inputs"))
        object.__setattr__(self, "inputs", inputs)
        goal = finite_array(self.goal_input, "Controller.goal_input", shape=(inputs.shape[1],))
        object.__setattr__(self, "goal_input", goal)
        W = np.shape(self.cells)[0] if np.ndim(self.cells) == 1 else -1
        M = inputs.shape[0]
        for name, shape in (("cells", (W,)), ("value", (W,)), ("input_index", (W,)),
                            ("allowed", (W, M))):
            if np.shape(getattr(self, name)) != shape:
                raise DimensionError(f"Controller.{name} has shape "
                                     f"{np.shape(getattr(self, name))}, expected {shape} "
                                     "(cells must be 1-D)")
        if not isinstance(self.plant_identity, dict):
            raise ParameterError("Controller.plant_identity must be a dict")

    @classmethod
    def from_synthesis(cls, abstraction: Abstraction, result: SynthesisResult,
                       goal_input=None) -> Controller:
        """Keep the winning part of a result; goal_input defaults to the smallest input."""
        instance_of(abstraction, "Controller.from_synthesis: abstraction", Abstraction)
        instance_of(result, "Controller.from_synthesis: result", SynthesisResult)
        if result.winning.shape != (abstraction.num_cells,):
            raise DimensionError(f"Controller.from_synthesis: the result has "
                                 f"{result.winning.size} cells, the abstraction "
                                 f"{abstraction.num_cells}; pass the abstraction it was solved on")
        win = np.flatnonzero(result.winning)
        inputs = abstraction.inputs
        if goal_input is None:
            goal_input = inputs[np.argmin(np.linalg.norm(inputs, axis=1))]
        goal_input = finite_array(goal_input, "Controller.from_synthesis: goal_input").reshape(-1)
        if result.allowed is not None:
            allowed = result.allowed[win].copy()
        else:
            allowed = np.zeros((win.size, inputs.shape[0]), dtype=bool)
            chosen = result.input_index[win]
            allowed[np.flatnonzero(chosen >= 0), chosen[chosen >= 0]] = True
        return cls(result.specification, abstraction.grid, inputs.copy(), abstraction.tau,
                   abstraction.domain_cells[win].copy(), result.value[win].copy(),
                   result.input_index[win].copy(), allowed, goal_input,
                   abstraction.inter_sample, dict(abstraction.plant_identity))

    @property
    def guarantee(self) -> str:
        """``GUARANTEE_CONTINUOUS`` if ``inter_sample``, else ``GUARANTEE_SAMPLED``."""
        return GUARANTEE_CONTINUOUS if self.inter_sample else GUARANTEE_SAMPLED

    @property
    def guarantee_text(self) -> str:
        """When the specification is guaranteed, in words (``GUARANTEES``)."""
        return GUARANTEES[self.guarantee]

    @property
    def num_winning(self) -> int:
        return int(self.cells.size)

    @property
    def num_goal(self) -> int:
        """Winning cells of value 0 (for reach specifications, the target cells)."""
        return 0 if self.specification == "safe" else int(np.count_nonzero(self.value == 0))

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
        safe_pos = np.maximum(pos, 0)
        index = np.where(inside, self.input_index[safe_pos], -1)
        value = np.where(inside, self.value[safe_pos], -1)
        goal = inside & (value == 0) & (self.specification != "safe")
        status = np.where(~inside, STATUS_OUTSIDE,
                          np.where(goal, STATUS_GOAL, STATUS_ACTIVE)).astype(np.int64)
        u = np.full((pos.size, self.inputs.shape[1]), np.nan)
        has_input = inside & (index >= 0)
        u[has_input] = self.inputs[index[has_input]]
        u[inside & (index < 0)] = self.goal_input
        return u, status, value

    def check_plant(self, plant, allow_identity_mismatch: bool = False) -> tuple[str, ...]:
        """Refuse to bind this controller to ``plant`` unless it was made for it.

        Checks n and m, the stored plant identity (``Plant.identity()``: name,
        bounds, a hash of the dynamics) and that every input of the alphabet
        lies in the plant's input box. With ``allow_identity_mismatch`` the
        differences are logged and returned instead (dimensions must match).

        Raises
        ------
        DimensionError, IdentityMismatchError
        """
        if self.grid.dim != plant.n or self.inputs.shape[1] != plant.m:
            raise DimensionError(f"controller is for n = {self.grid.dim}, m = "
                                 f"{self.inputs.shape[1]}; {plant.name} has n = {plant.n}, "
                                 f"m = {plant.m}")
        differences = list(check_identity(plant.identity(), self.plant_identity, "controller",
                                          allow_identity_mismatch))
        box = plant.input_box
        outside = ~box.contains(self.inputs, tolerance=1e-12 * (1.0 + np.abs(self.inputs)).max())
        if np.any(outside):
            message = (f"controller inputs {self.inputs[outside][:3].tolist()} lie outside "
                       f"{plant.name}'s input box {box}")
            if not allow_identity_mismatch:
                raise IdentityMismatchError(message + "; use the plant it was synthesized for, "
                                            "or pass allow_identity_mismatch=True",
                                            ("input_box",))
            _log.warning("%s (allowed by the caller)", message)
            differences.append("input_box")
        return tuple(differences)

    # -- persistence --------------------------------------------------------------

    def save(self, path: str | Path) -> Path:
        """Write to ``.npz`` with kind, format version and identity (``controller_file``)."""
        return write_controller_file(path, vars(self))

    @classmethod
    def load(cls, path: str | Path) -> Controller:
        """Read and check a file written by ``save`` (FileFormatError naming the field)."""
        return cls(**read_controller_file(path))
