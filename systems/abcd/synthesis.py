r"""Controller synthesis on the abstraction: reachability, reach-avoid, safety.

Reachability (paper Algorithm 5, the fixed point of eq. 4.1.26-4.1.27):

    Y_0 = Z2,   Y_{i+1} = pre(Y_i) u Z2,   pre(Y) = {x2 | exists u: F2(x2, u) != empty,
                                                         F2(x2, u) subset of Y},

computed level by level: the cells first added at step i have worst-case
value V = i (steps to the goal under the worst disturbance), exactly SCOTS's
Dijkstra-style ``solve_reachability_game`` value (its M(x, u) is the largest V
over the post, V(x) = 1 + min_u M(x, u)). A cell's input is the first input
(lowest index) that attains its value.

Instead of predecessor lists, each step asks "is the post box inside Y_i?"
with a summed-area table of the complement of Y_i (``boxcount``), and only
for the cells near the cells added in the previous step: a post can newly
fit in Y_i only if it meets them, and posts lie within
``[offset_min, offset_max]`` of their source, so a box dilation of the new
cells bounds the candidates.

Reach-avoid: the same with the avoid cells removed from the game (they are
never won, and their own transitions are unusable), as SCOTS does through
``compute_gb(..., avoid)``.

Safety / invariance (greatest fixed point): Y_0 = S2,
Y_{i+1} = Y_i n pre(Y_i); the controller is set-valued, every input whose
post stays in the fixed point.

Reach-and-stay (``solve_reach_stay``): a reach controller promises nothing
once the goal is reached (its held goal input may drift out). Reach-and-stay
first solves safety on the goal -- the largest part G* of the goal that can
be kept invariant -- then reachability of G*; on G* it applies the safety
controller, so the state reaches the goal within V(x0) samples and stays in
it for ever.

Every working array spans the domain's window (``cells``), not the whole
grid, and the memory the game needs is estimated and checked first.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

import systems.abcd.kernels.compiled_game as compiled_game
from systems.abcd.abstraction import Abstraction
from systems.abcd.kernels.numpy_game import NumpyGame, reach_numpy, safe_numpy
from systems.errors import DimensionError, ParameterError
from systems.progress import ProgressCallback
from systems.validation import finite_array, instance_of, one_of, positive_integer

_log = logging.getLogger(__name__)

UNREACHED = -1
"""Value of a cell that is not in the winning domain."""

SPECIFICATIONS = ("reach", "reach_avoid", "reach_stay", "reach_avoid_stay", "safe")
"""The specification names a synthesis result (and a controller) can carry."""

FIXED_POINTS = ("compiled", "numpy")
"""``SynthesisOptions.fixed_point`` values: the compiled steps or the summed-area tables."""

STAY_SPECIFICATIONS = ("reach_stay", "reach_avoid_stay")
"""Specifications whose value-0 cells hold a safety controller that keeps the state there."""


@dataclass(frozen=True)
class SynthesisOptions:
    """Options of the synthesis.

    Attributes
    ----------
    input_cost : ndarray (M,), optional
        Tie-break among the inputs that attain a cell's value: the cheapest
        wins (then the lowest index). None takes the lowest index, as SCOTS
        takes the first input it finds. E.g. |u|^2 for least effort.
    chunk_pairs : int
        (cell, input) pairs examined at once; bounds the temporaries.
    memory_limit_bytes : int, optional
        Refuse games whose estimated footprint exceeds it (default 80 % of
        the available memory).
    fixed_point : str
        How the fixed points are computed: ``"compiled"`` (default: the numba
        steps of ``kernels.compiled_game``) or ``"numpy"`` (summed-area tables,
        ``kernels.numpy_game``); both give the same result.
    """

    input_cost: np.ndarray | None = None
    chunk_pairs: int = 1 << 20
    memory_limit_bytes: int | None = None
    fixed_point: str = "compiled"

    def __post_init__(self):
        if self.input_cost is not None:
            cost = finite_array(self.input_cost, "SynthesisOptions.input_cost").reshape(-1)
            object.__setattr__(self, "input_cost", cost)
        object.__setattr__(self, "chunk_pairs",
                           positive_integer(self.chunk_pairs, "SynthesisOptions.chunk_pairs"))
        if self.memory_limit_bytes is not None:
            object.__setattr__(self, "memory_limit_bytes", positive_integer(
                self.memory_limit_bytes, "SynthesisOptions.memory_limit_bytes"))
        one_of(self.fixed_point, "SynthesisOptions.fixed_point", FIXED_POINTS)


@dataclass(frozen=True)
class SynthesisResult:
    """Winning domain, value function and inputs, per domain cell of the abstraction.

    Attributes
    ----------
    specification : str
        One of ``SPECIFICATIONS``.
    winning : ndarray of bool (D,)
    value : ndarray of int32 (D,)
        Worst-case steps to the goal (reach); 0 on winning cells (safe); -1 outside.
    input_index : ndarray of int32 (D,)
        Chosen input per winning cell (-1 elsewhere; -1 on the goal cells of a
        reach controller, which need none; the safety input on the kept goal
        of a reach-and-stay controller).
    allowed : ndarray of bool (D, M) or None
        Safety (and the kept goal of reach-and-stay): every input that keeps
        the post in the winning domain.
    iterations : int
        Fixed-point iterations.
    seconds : float
    """

    specification: str
    winning: np.ndarray
    value: np.ndarray
    input_index: np.ndarray
    allowed: np.ndarray | None
    iterations: int
    seconds: float

    @property
    def num_winning(self) -> int:
        return int(np.count_nonzero(self.winning))

    @property
    def num_goal(self) -> int:
        """Winning cells of value 0 (the target cells a reach game starts from)."""
        return int(np.count_nonzero(self.winning & (self.value == 0)))


def _cell_set(mask, abstraction: Abstraction, name: str) -> np.ndarray:
    """A set of cells given on the grid (num grid cells,) or on the domain (D,) -> (D,) bool."""
    mask = np.asarray(mask)
    if mask.dtype != bool:
        raise DimensionError(f"synthesis: {name} must be a bool mask, got dtype {mask.dtype}")
    if mask.shape == (abstraction.grid.num_cells,):
        return mask[abstraction.domain_cells]
    if mask.shape == (abstraction.num_cells,):
        return mask.copy()
    raise DimensionError(f"synthesis: {name} has shape {mask.shape}; give one bool per grid cell "
                         f"({abstraction.grid.num_cells}) or per domain cell "
                         f"({abstraction.num_cells})")


def solve_reach(abstraction: Abstraction, target, avoid=None,
                options: SynthesisOptions | None = None,
                progress: ProgressCallback | None = None) -> SynthesisResult:
    """Reachability (Algorithm 5) or, with ``avoid``, reach-avoid: worst-case value and inputs.

    ``target`` and ``avoid`` are bool masks over the grid's cells or the
    domain's cells; avoid cells are removed from the target.
    """
    start = time.perf_counter()
    options = _options(options)
    instance_of(abstraction, "synthesis: abstraction", Abstraction)
    D, M = abstraction.num_cells, abstraction.num_inputs
    goal = _cell_set(target, abstraction, "target")
    blocked = np.zeros(D, dtype=bool) if avoid is None else _cell_set(avoid, abstraction, "avoid")
    blocked |= abstraction.avoid_cells
    goal &= ~blocked
    if not goal.any():
        raise ParameterError("solve_reach: the target holds no domain cell (outside the grid or "
                             "the domain, or entirely in the avoid set); enlarge it")
    cost = _input_cost(options, M)
    usable = abstraction.valid_pairs & ~np.repeat(blocked, M)
    if options.fixed_point == "compiled":
        won, value, choice, level = compiled_game.reach(
            abstraction, goal, blocked, usable, cost, options.memory_limit_bytes, progress)
    else:
        won, value, choice, level = reach_numpy(NumpyGame(abstraction, options, safety=False),
                                                 goal, blocked, usable, cost, progress)
    seconds = time.perf_counter() - start
    _log.info("reach: %d of %d cells win, %d levels, %.3f s", won.sum(), D, level, seconds)
    return SynthesisResult("reach" if avoid is None else "reach_avoid", won, value, choice, None,
                           level, seconds)


def _options(options: SynthesisOptions | None) -> SynthesisOptions:
    if options is None:
        return SynthesisOptions()
    return instance_of(options, "synthesis: options", SynthesisOptions)


def _input_cost(options: SynthesisOptions, M: int) -> np.ndarray:
    if options.input_cost is None:
        return np.arange(M, dtype=float)  # lowest index first
    cost = options.input_cost
    if cost.shape != (M,):
        raise DimensionError(f"SynthesisOptions.input_cost must have one finite value per input "
                             f"({M}), got shape {cost.shape}")
    # The rank of each input in (cost, index) order: ties go to the lowest index.
    order = np.argsort(cost, kind="stable")
    rank = np.empty(M)
    rank[order] = np.arange(M)
    return rank


def solve_safe(abstraction: Abstraction, safe, options: SynthesisOptions | None = None,
               progress: ProgressCallback | None = None) -> SynthesisResult:
    """Safety / invariance: the greatest fixed point Y = Y n pre(Y) inside ``safe``, set-valued."""
    start = time.perf_counter()
    options = _options(options)
    instance_of(abstraction, "synthesis: abstraction", Abstraction)
    D, M = abstraction.num_cells, abstraction.num_inputs
    keep = _cell_set(safe, abstraction, "safe") & ~abstraction.avoid_cells
    usable = abstraction.valid_pairs
    if options.fixed_point == "compiled":
        keep, allowed, iterations = compiled_game.safe(abstraction, keep, usable,
                                                       options.memory_limit_bytes, progress)
    else:
        keep, allowed, iterations = safe_numpy(NumpyGame(abstraction, options, safety=True), keep,
                                                usable, progress)
    choice = np.full(D, -1, dtype=np.int32)
    for j in np.argsort(_input_cost(options, M))[::-1]:  # the cheapest allowed input is kept
        choice[allowed[:, j]] = j
    value = np.where(keep, 0, UNREACHED).astype(np.int32)
    seconds = time.perf_counter() - start
    _log.info("safe: %d of %d cells win, %d iterations, %.3f s", keep.sum(), D, iterations,
              seconds)
    return SynthesisResult("safe", keep, value, choice, allowed, iterations, seconds)


def solve_reach_stay(abstraction: Abstraction, target, avoid=None,
                     options: SynthesisOptions | None = None,
                     progress: ProgressCallback | None = None) -> SynthesisResult:
    """Reach-and-stay: safety on the goal (G*), then reach G*; see the module docstring.

    Value 0 marks G*, where the safety controller's input (the cheapest
    allowed) is applied; elsewhere the reach values and inputs of G*.

    Raises
    ------
    ParameterError
        If no cell of the target can be kept in it (G* is empty).
    """
    start = time.perf_counter()
    goal = _cell_set(target, abstraction, "target")
    if avoid is not None:
        goal &= ~_cell_set(avoid, abstraction, "avoid")
    kept = solve_safe(abstraction, goal, options, progress)
    if not kept.winning.any():
        raise ParameterError("solve_reach_stay: no cell of the target can be kept in it under "
                             "every admissible disturbance (the safety game on the target is "
                             "empty); enlarge the target or refine the grid")
    reach = solve_reach(abstraction, kept.winning, avoid, options, progress)
    stay = kept.winning
    choice = np.where(stay, kept.input_index, reach.input_index).astype(np.int32)
    allowed = np.zeros_like(kept.allowed)
    allowed[stay] = kept.allowed[stay]
    chosen = np.flatnonzero(~stay & (choice >= 0))
    allowed[chosen, choice[chosen]] = True
    name = "reach_stay" if avoid is None else "reach_avoid_stay"
    return SynthesisResult(name, reach.winning, reach.value, choice, allowed,
                           kept.iterations + reach.iterations, time.perf_counter() - start)
