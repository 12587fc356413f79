r"""The growth bound L(u) of eq. (4.1.16), derived by interval arithmetic on the Jacobian.

For x' = f(x, u) the matrix L must satisfy, for all x in the state box K and
all u in the input cell (or at the one input value),

.. math::

    L_{ii} \ge \sup D_i f_i(x, u), \qquad L_{ij} \ge \sup |D_j f_i(x, u)| \quad (i \ne j).

``DerivedGrowthBound`` differentiates the plant's symbolic f once
(:meth:`ExpressionGraph.derivative`: exact structural zeros, d|a| = sign(a) da,
d max(a, b) selecting da or db) and bounds every entry with the interval
arithmetic of :mod:`systems.plants.interval` over the box: L_ii is the upper
end of the enclosure of D_i f_i, L_ij the larger magnitude of the enclosure of
D_j f_i. Interval arithmetic over-approximates, so L is sound (never below a
Jacobian entry at any point of the box, rounding included) and can be loose
where a variable occurs several times; ``splits`` > 1 cuts each state
dimension the Jacobian depends on into that many pieces and takes the largest
bound over the pieces (tighter, splits^d evaluations, one numpy pass).

Where an entry is undefined on a box by interval arithmetic (a denominator
interval containing 0, ...) the box is bisected along its widest relevant
dimension, up to ``MAX_BISECTIONS`` times and ``MAX_BOXES`` pieces; an entry
that still fails raises :class:`~systems.errors.GrowthBoundError` naming the
entry, the subexpression and the intervals. Piecewise functions
(if_then_else, ceil, floor of the state) and unbounded entries raise it too.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from systems.box import Box
from systems.errors import DimensionError, GrowthBoundError, UnsupportedExpressionError
from systems.plants.expression_graph import ExpressionGraph
from systems.plants.interval_program import DOMAIN_FAILURES, IntervalProgram
from systems.validation import finite_array, positive_integer

MAX_BISECTIONS = 16
"""Rounds of bisection of boxes on which an entry is undefined before giving up."""

MAX_BOXES = 1 << 16
"""Largest number of boxes evaluated at once (initial splits times bisections)."""


class DerivedGrowthBound:
    """L(u) over state boxes from the symbolic vector field (see module docstring).

    Parameters
    ----------
    x_vars, u_vars : sequences of pydrake.symbolic.Variable
    expressions : sequence of Expression
        f_i(x, u), one per state.
    state_names, input_names : sequences of str
        Used in messages.
    name : str
        The plant's name, used in messages.
    """

    def __init__(self, x_vars, u_vars, expressions, state_names: Sequence[str],
                 input_names: Sequence[str], name: str = "plant"):
        self.n, self.m = len(x_vars), len(u_vars)
        self.name = str(name)
        self.names = list(state_names) + list(input_names)
        self.graph = ExpressionGraph(list(x_vars) + list(u_vars), self.names)
        f = [self.graph.add_expression(e) for e in expressions]
        self.entries: list[tuple[int, int]] = []
        nodes = []
        for i in range(self.n):
            for j in range(self.n):
                try:
                    d = self.graph.derivative(f[i], j)
                except UnsupportedExpressionError as error:
                    raise self._error((i, j), str(error), error.subexpression) from None
                if d != self.graph.zero:
                    self.entries.append((i, j))
                    nodes.append(d)
        self.jacobian_nodes = nodes
        self.program = None
        for entry, node in zip(self.entries, nodes, strict=True):
            try:
                IntervalProgram(self.graph, [node])
            except UnsupportedExpressionError as error:
                raise self._error(entry, str(error), error.subexpression) from None
        self.program = IntervalProgram(self.graph, nodes)
        self.state_dependence = 0
        for node in nodes:
            self.state_dependence |= self.graph.depends[node]

    def entry_label(self, entry: tuple[int, int]) -> str:
        i, j = entry
        return f"D_{j + 1} f_{i + 1} (d {self.names[i]}' / d {self.names[j]})"

    def _error(self, entry, reason: str, subexpression: str = "") -> GrowthBoundError:
        return GrowthBoundError(f"{self.name}: cannot derive the growth bound: entry "
                                f"{self.entry_label(entry)}: {reason}", entry, subexpression)

    # -- evaluation --------------------------------------------------------------------

    def matrix(self, u, state_box: Box, splits: int = 1) -> np.ndarray:
        """L (n, n) for one input value (m,) or input cell (a Box) over ``state_box``."""
        lower, upper = self._input_bounds(u)
        return self.matrices(lower[None, :], upper[None, :], state_box, splits)[0]

    def matrices(self, input_lower, input_upper, state_box: Box, splits: int = 1) -> np.ndarray:
        """L (M, n, n) for M input cells [input_lower[k], input_upper[k]] over ``state_box``."""
        splits = positive_integer(splits, "splits")
        if not isinstance(state_box, Box) or state_box.dim != self.n:
            raise DimensionError(f"{self.name}: state_box must be a Box of dimension {self.n}, "
                                 f"got {state_box!r}")
        input_lower = np.atleast_2d(np.asarray(input_lower, dtype=float))
        input_upper = np.atleast_2d(np.asarray(input_upper, dtype=float))
        if input_lower.shape != input_upper.shape or input_lower.shape[1:] != (self.m,):
            raise DimensionError(f"{self.name}: input bounds must have shape (M, {self.m}), got "
                                 f"{input_lower.shape} and {input_upper.shape}")
        cases = input_lower.shape[0]
        box_lower, box_upper = self._initial_boxes(state_box, splits)
        pieces = box_lower.shape[0]
        lower = np.concatenate([np.broadcast_to(box_lower, (cases, pieces, self.n)),
                                np.broadcast_to(input_lower[:, None], (cases, pieces, self.m))],
                               axis=2).reshape(-1, self.n + self.m)
        upper = np.concatenate([np.broadcast_to(box_upper, (cases, pieces, self.n)),
                                np.broadcast_to(input_upper[:, None], (cases, pieces, self.m))],
                               axis=2).reshape(-1, self.n + self.m)
        owner = np.repeat(np.arange(cases), pieces)
        L = np.zeros((cases, self.n, self.n))
        if self.entries:
            rows, cols = np.array(self.entries).T
            L[:, rows, cols] = self._bound(lower, upper, owner, cases)
        self._check_finite(L)
        return L

    def _input_bounds(self, u) -> tuple[np.ndarray, np.ndarray]:
        if isinstance(u, Box):
            if u.dim != self.m:
                raise DimensionError(f"{self.name}: the input cell has dimension {u.dim}, "
                                     f"m = {self.m}")
            return u.lower.copy(), u.upper.copy()
        value = finite_array(u, "u", shape=(self.m,))
        return value, value.copy()

    def _initial_boxes(self, box: Box, splits: int):
        """The state box cut into ``splits`` pieces along each dimension the Jacobian uses."""
        edges = []
        for k in range(self.n):
            cut = splits if (self.state_dependence >> k) & 1 and np.isfinite(box.width[k]) else 1
            edges.append(np.linspace(box.lower[k], box.upper[k], cut + 1) if cut > 1
                         else np.array([box.lower[k], box.upper[k]]))
        grids = np.meshgrid(*[np.arange(len(e) - 1) for e in edges], indexing="ij")
        index = np.stack([g.reshape(-1) for g in grids], axis=1)
        if index.shape[0] > MAX_BOXES:
            raise GrowthBoundError(f"{self.name}: splits = {splits} gives {index.shape[0]} boxes "
                                   f"(more than {MAX_BOXES}); use fewer splits")
        lower = np.stack([edges[k][index[:, k]] for k in range(self.n)], axis=1)
        upper = np.stack([edges[k][index[:, k] + 1] for k in range(self.n)], axis=1)
        return lower, upper

    def _bound(self, lower, upper, owner, cases: int) -> np.ndarray:
        """Largest bound of each entry over the boxes of each case: (cases, entries)."""
        diagonal = np.array([i == j for i, j in self.entries])
        best = np.full((cases, len(self.entries)), -np.inf)
        for round_ in range(MAX_BISECTIONS + 1):
            result = self.program.evaluate(lower, upper)
            ok = result.failed_node == -1
            magnitude = np.maximum(np.abs(result.lower[ok]), np.abs(result.upper[ok]))
            np.maximum.at(best, owner[ok], np.where(diagonal, result.upper[ok], magnitude))
            if np.all(ok):
                return best
            bad = ~ok
            if round_ == MAX_BISECTIONS or 2 * np.count_nonzero(bad) > MAX_BOXES:
                self._raise_failure(lower[bad], upper[bad], round_)
            failed = self.program.evaluate(lower[bad], upper[bad], trace=True).failed_node
            lower, upper, owner = self._bisect(lower[bad], upper[bad], owner[bad], failed)
        return best  # not reached: the last round returns or raises

    def _bisect(self, lower, upper, owner, failed):
        """Each box cut in two across its widest dimension that its failed node depends on."""
        width = upper - lower
        nodes, inverse = np.unique(failed, return_inverse=True)
        uses = np.array([[(self.graph.depends[int(f)] >> k) & 1 for k in range(width.shape[1])]
                         for f in nodes], dtype=bool)[inverse.reshape(-1)]
        usable = uses & np.isfinite(width) & (width > 0)
        stuck = ~usable.any(axis=1)
        if np.any(stuck):
            self._raise_failure(lower[stuck], upper[stuck], -1)
        rows = np.arange(width.shape[0])
        dimension = np.argmax(np.where(usable, width, -np.inf), axis=1)
        middle = 0.5 * (lower[rows, dimension] + upper[rows, dimension])
        left_upper = upper.copy()
        left_upper[rows, dimension] = middle
        right_lower = lower.copy()
        right_lower[rows, dimension] = middle
        return (np.concatenate([lower, right_lower]), np.concatenate([left_upper, upper]),
                np.concatenate([owner, owner]))

    def _raise_failure(self, lower, upper, rounds: int):
        traced = self.program.evaluate(lower[:1], upper[:1], keep=True)
        node, detail = int(traced.failed_node[0]), traced.nodes
        entry = next(e for e, d in zip(self.entries, self.jacobian_nodes, strict=True)
                     if node in set(self.graph.reachable([d])))
        arguments = ", ".join(f"{self.graph.describe(a, limit=80)} in [{detail[a][0][0]:.6g}, "
                              f"{detail[a][1][0]:.6g}]" for a in self.graph.args[node])
        box = ", ".join(f"{name} in [{lo:.6g}, {hi:.6g}]"
                        for name, lo, hi in zip(self.names, lower[0], upper[0], strict=True))
        text = self.graph.describe(node)
        after = (f" after {rounds} bisections" if rounds > 0 else
                 " (no dimension left to bisect)" if rounds < 0 else "")
        raise self._error(entry, f"{DOMAIN_FAILURES.get(self.graph.ops[node], 'undefined')}"
                          f"{after}: {text}, where {arguments}, on the box {box}; shrink the state "
                          "box or the input cell, or give a hand-written growth bound", text)

    def _check_finite(self, L) -> None:
        bad = np.argwhere(~np.isfinite(L))
        if bad.size:
            _, i, j = (int(v) for v in bad[0])
            raise self._error((i, j), "the entry is unbounded over the box (an unbounded state "
                              "or input range enters it); give finite bounds")
