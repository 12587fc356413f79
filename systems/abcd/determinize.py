r"""One input per winning cell: the determinized controller and its documented rule.

A synthesized controller may be set-valued (safety, the kept goal of
reach-and-stay: every allowed input) and its single inputs follow whatever
tie-break its synthesis used. ``determinize`` keeps exactly one input per
winning cell that needs one, chosen by the rule ``RULE``:

1. least value: the least worst-case successor value

   .. math:: M(x, u) = \max_{x' \in F_2(x, u)} V(x'),

   among the candidate inputs (below);
2. then least effort :math:`|u|^2` (the same order as :math:`|u|`, in the
   input's units squared);
3. then the lowest input index.

The candidates of a cell of value V(x) are the inputs whose post lies in the
winning domain with M(x, u) <= max(V(x) - 1, 0): on a cell of value V > 0
the inputs that bring the worst case one step closer (the least M is V - 1
there, by the definition of V as the fixed point's level), on a cell of value
0 that needs an input (safety, the kept goal of reach-and-stay) the inputs
that keep every successor in the value-0 cells. Reach goal cells keep no input
(``goal_input`` is applied there).

With the ``abstraction`` the rule is applied from the transitions themselves:
M(x, u) is recomputed for every (winning cell, input), so the result does not
depend on the synthesis's tie-break. Without it, the candidates are the
controller's ``allowed`` inputs (one per cell of value V > 0: the synthesis's
choice, which attains the least value; ``SynthesisOptions(input_cost=|u|^2)``
makes its tie-break this rule's), and only steps 2-3 choose among them.

Every determinized controller is a ``Controller`` whose ``allowed`` row holds
only the chosen input, so ``verify_controller``, the lookup and the closed
loops take it unchanged.

An automaton-carrying ``ProductController`` (``determinize_product``) holds
one input per winning product state (q, x) already; with the abstraction the
rule is applied on the product: the successor of (q, x) through a post cell x'
is (delta(q, L(x')), x'), so

.. math:: M(q, x, u) = \max_{x' \in F_2(x, u)} V(\delta(q, L(x')), x'),

with the candidates M <= V(q, x) - 1 where V > 0 and, on the accepting states
of a Büchi task (V = 0), every input whose successors all win; a completed
co-safe task (accepting q) needs no input.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from systems.abcd.abstraction import Abstraction
from systems.abcd.controller import Controller
from systems.abcd.product_controller import ProductController
from systems.abcd.synthesis import STAY_SPECIFICATIONS
from systems.errors import IdentityMismatchError, SolverFailedError
from systems.validation import instance_of

RULE = "least_value_then_effort_then_index"
"""The name of the rule (recorded in compact controller files)."""

NO_CANDIDATE = np.iinfo(np.int64).max
"""M(x, u) of an input whose post leaves the winning domain (or is empty)."""

PAIRS_PER_CHUNK = 1 << 16
"""(cell, input) pairs whose posts are enumerated at once."""


def input_effort(inputs) -> np.ndarray:
    """|u|^2 per input (M,): the second key of ``RULE``."""
    inputs = np.atleast_2d(np.asarray(inputs, dtype=float))
    return np.sum(inputs * inputs, axis=1)


def needs_input(controller: Controller) -> np.ndarray:
    """(W,) bool: the winning cells that carry an input (all but the goal cells of reach)."""
    if controller.specification == "safe" or controller.specification in STAY_SPECIFICATIONS:
        return np.ones(controller.num_winning, dtype=bool)
    return controller.value > 0


def choose(candidates: np.ndarray, effort: np.ndarray,
           successor_value: np.ndarray | None = None) -> np.ndarray:
    """Per row of ``candidates`` (W, M) the index chosen by ``RULE`` (-1 for an empty row).

    ``successor_value`` (W, M) is M(x, u) (least first); None treats every candidate alike.
    """
    W, M = candidates.shape
    if W == 0:
        return np.zeros(0, dtype=np.int32)
    first = np.zeros((W, M)) if successor_value is None else successor_value.astype(float)
    # lexsort: the last key is the primary one; rank inputs by (M(x, u), effort, index).
    order = np.lexsort((np.broadcast_to(np.arange(M), (W, M)),
                        np.broadcast_to(effort, (W, M)), first,
                        ~candidates), axis=1)
    best = order[:, 0]
    return np.where(candidates[np.arange(W), best], best, -1).astype(np.int32)


def determinize(controller: Controller, abstraction: Abstraction | None = None) -> Controller:
    """The controller with one input per winning cell chosen by ``RULE`` (module docstring).

    Parameters
    ----------
    controller : Controller
    abstraction : Abstraction, optional
        The abstraction the controller was synthesized on; with it, the least
        worst-case successor value is recomputed from its transitions.

    Raises
    ------
    IdentityMismatchError
        The abstraction is not the controller's (grid, tau or inputs differ).
    SolverFailedError
        A cell that needs an input has no candidate (the controller does not
        belong to this abstraction's game).
    """
    instance_of(controller, "determinize: controller", Controller)
    needs = needs_input(controller)
    effort = input_effort(controller.inputs)
    if abstraction is None:
        candidates = controller.allowed & needs[:, None]
        chosen = choose(candidates, effort)
    else:
        instance_of(abstraction, "determinize: abstraction", Abstraction)
        _check_same_game(controller, abstraction)
        successor = successor_values(controller, abstraction)
        bound = np.maximum(controller.value.astype(np.int64) - 1, 0)
        candidates = (successor <= bound[:, None]) & needs[:, None]
        chosen = choose(candidates, effort, np.where(candidates, successor, 0))
    missing = needs & (chosen < 0)
    if np.any(missing):
        cell = int(controller.cells[np.flatnonzero(missing)[0]])
        raise SolverFailedError(f"determinize: {int(missing.sum())} winning cells have no "
                                f"candidate input (first: cell {cell}); the controller was not "
                                "synthesized on this abstraction", "no candidate")
    allowed = np.zeros_like(controller.allowed)
    rows = np.flatnonzero(chosen >= 0)
    allowed[rows, chosen[rows]] = True
    return Controller(controller.specification, controller.grid, controller.inputs,
                      controller.tau, controller.cells, controller.value, chosen, allowed,
                      controller.goal_input, controller.inter_sample,
                      dict(controller.plant_identity))


def determinize_product(controller: ProductController,
                        abstraction: Abstraction | None = None) -> ProductController:
    """One input per winning product state chosen by ``RULE`` (module docstring).

    Without ``abstraction`` the controller is returned as it is (its synthesis keeps one
    input per product state, the lowest-ranked of least value).

    Raises
    ------
    IdentityMismatchError, SolverFailedError
        As ``determinize``.
    """
    instance_of(controller, "determinize_product: controller", ProductController)
    if abstraction is None:
        return controller
    instance_of(abstraction, "determinize_product: abstraction", Abstraction)
    _check_same_game(controller, abstraction)
    effort = input_effort(controller.inputs)
    index = controller.input_index.copy()
    columns = np.arange(controller.cells.size)
    co_safe = controller.condition == "co_safe"
    for q in range(controller.num_states):
        if co_safe and controller.accepting[q]:
            continue  # the task is done: the goal input
        rows = np.flatnonzero(controller.value[q] >= 0)
        successor = controller.value[controller.next_state[q].astype(np.int64), columns]
        maxima = post_maxima(controller.cells, successor.astype(np.int64), abstraction,
                             controller.cells, rows)
        value = controller.value[q, rows].astype(np.int64)
        bound = np.where(value > 0, value - 1, 0 if co_safe else NO_CANDIDATE - 1)
        candidates = maxima <= bound[:, None]
        chosen = choose(candidates, effort, np.where(candidates, maxima, 0))
        if np.any(chosen < 0):
            raise SolverFailedError(f"determinize_product: {int(np.sum(chosen < 0))} winning "
                                    f"product states of q = {q} have no candidate input; the "
                                    "controller was not synthesized on this abstraction",
                                    "no candidate")
        index[q, rows] = chosen
    return replace(controller, input_index=index)


def _check_same_game(controller, abstraction: Abstraction) -> None:
    if (abstraction.grid != controller.grid or abstraction.tau != controller.tau
            or abstraction.inputs.shape != controller.inputs.shape
            or not np.array_equal(abstraction.inputs, controller.inputs)):
        raise IdentityMismatchError("determinize: the controller was not synthesized on this "
                                    "abstraction (grid, tau or inputs differ); pass its own",
                                    ("grid", "tau", "inputs"))


def successor_values(controller: Controller, abstraction: Abstraction) -> np.ndarray:
    """M(x, u) (W, M) of every winning cell and input: the largest value over the post.

    ``NO_CANDIDATE`` where the post is empty or meets a cell outside the winning domain.
    """
    return post_maxima(controller.cells, controller.value.astype(np.int64), abstraction,
                       controller.cells, np.arange(controller.num_winning))


def post_maxima(cells: np.ndarray, cell_value: np.ndarray, abstraction: Abstraction,
                sources: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """max of ``cell_value`` over F2(x, u) for the cells ``sources[rows]`` and every input.

    ``cells`` are sorted flat indices, ``cell_value`` (len(cells),) their values (< 0:
    losing); a post cell that is not in ``cells`` or loses gives ``NO_CANDIDATE``, as an
    empty post does. Returns (len(rows), M) int64.
    """
    M = abstraction.num_inputs
    out = np.full((rows.size, M), NO_CANDIDATE, dtype=np.int64)
    if rows.size == 0:
        return out
    local = abstraction.local_index(sources[rows])
    if np.any(local < 0):
        raise IdentityMismatchError("determinize: a winning cell is not in the abstraction's "
                                    "domain; pass the abstraction the controller was made on",
                                    ("domain_cells",))
    value = np.where(cell_value >= 0, cell_value, NO_CANDIDATE).astype(np.int64)
    pair_rows = np.repeat(np.arange(rows.size), M)
    inputs = np.tile(np.arange(M), rows.size)
    for first in range(0, pair_rows.size, PAIRS_PER_CHUNK):
        r, j = pair_rows[first:first + PAIRS_PER_CHUNK], inputs[first:first + PAIRS_PER_CHUNK]
        out[r, j] = _post_maximum(cells, value, abstraction, local[r], j)
    return out


def _post_maximum(cells: np.ndarray, value: np.ndarray, abstraction: Abstraction,
                  local: np.ndarray, j: np.ndarray) -> np.ndarray:
    """The largest ``value`` over each pair's post box; NO_CANDIDATE if any cell loses."""
    grid = abstraction.grid
    lower, extent = abstraction.post_box(local, j)
    best = np.where(extent[:, 0] > 0, np.int64(-1), NO_CANDIDATE)
    largest = extent.max(axis=0)
    for offset in np.ndindex(*[int(e) for e in largest]):
        inside = np.all(np.asarray(offset)[None, :] < extent, axis=1) & (best != NO_CANDIDATE)
        if not inside.any():
            continue
        flat = grid.multi_to_flat(lower[inside] + np.asarray(offset)[None, :])
        pos = np.minimum(np.searchsorted(cells, flat), cells.size - 1)
        found = np.where(cells[pos] == flat, value[pos], NO_CANDIDATE)
        rows = np.flatnonzero(inside)
        best[rows] = np.maximum(best[rows], found)
    return best
