"""Interval evaluation of nodes of an ExpressionGraph over a batch of boxes.

``IntervalProgram(graph, outputs)`` checks once that every node the outputs
need has an interval enclosure (``if_then_else`` and its conditions have
none: a piecewise function may jump, and the growth bound needs a Lipschitz
vector field), then :meth:`IntervalProgram.evaluate` bounds the outputs over B
boxes at once, one numpy operation per node, each node once (common
subexpressions were merged in the graph). A node outside its function's
domain on a box (a division by an interval containing 0, ...) makes that box's
result NaN and is recorded as the box's first failure, so that the caller can
split the box or name the subexpression.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

import systems.plants.interval as iv
from systems.errors import UnsupportedExpressionError
from systems.plants.expression_graph import ExpressionGraph

_UNARY = {"sin": iv.sin, "cos": iv.cos, "tan": iv.tan, "asin": iv.asin, "acos": iv.acos,
          "atan": iv.atan, "sinh": iv.sinh, "cosh": iv.cosh, "tanh": iv.tanh, "exp": iv.exp,
          "log": iv.log, "sqrt": iv.sqrt, "abs": iv.absolute, "ceil": iv.ceil,
          "floor": iv.floor, "sign": iv.sign}
_BINARY = {"div": iv.divide, "atan2": iv.atan2, "min": iv.minimum, "max": iv.maximum}
SUPPORTED = frozenset({"const", "var", "add", "mul", "pow", "maxsel", "minsel", *_UNARY,
                       *_BINARY})

UNTRACED = -2
"""``failed_node`` of a box whose result is undefined when nodes were not traced."""

DOMAIN_FAILURES = {
    "div": "a division by an interval containing 0",
    "log": "log of an interval reaching 0 or below",
    "sqrt": "sqrt of an interval reaching below 0",
    "pow": "pow of a base interval outside the exponent's domain (below 0 with a real "
           "exponent, or containing 0 with a negative one)",
    "tan": "tan over an interval containing a pole pi/2 + k pi",
    "asin": "asin of an interval leaving [-1, 1]",
    "acos": "acos of an interval leaving [-1, 1]",
}
"""Why a node can be undefined on a box, by operation."""


@dataclass(frozen=True)
class IntervalResult:
    """Bounds of the outputs over each box.

    Attributes
    ----------
    lower, upper : ndarray (B, K)
        Enclosure of output k over box b (NaN where the box failed).
    failed_node : ndarray (B,) of int
        -1 where box b is fine; else the first node undefined on it (``trace=True``)
        or ``UNTRACED``.
    nodes : dict, optional
        Every node's (lo, hi) when asked for (``keep=True``), for diagnostics.
    """

    lower: np.ndarray
    upper: np.ndarray
    failed_node: np.ndarray
    nodes: dict | None = None


class IntervalProgram:
    """Enclosures of ``outputs`` (graph nodes) over boxes of the graph's variables."""

    def __init__(self, graph: ExpressionGraph, outputs: Sequence[int]):
        self.graph = graph
        self.outputs = [int(o) for o in outputs]
        self.order = graph.reachable(self.outputs)
        for n in self.order:
            if graph.ops[n] not in SUPPORTED:
                text = graph.describe(n)
                raise UnsupportedExpressionError(
                    f"{text} has no interval enclosure ({graph.ops[n]} is piecewise or logical); "
                    "write the vector field without it, or give a hand-written growth bound",
                    text)
        self._outputs = frozenset(self.outputs)
        last_use = {}
        for position, n in enumerate(self.order):
            for a in graph.args[n]:
                last_use[a] = position
        for o in self.outputs:
            last_use[o] = len(self.order)
        self._release = {}
        for n, position in last_use.items():
            self._release.setdefault(position, []).append(n)

    def evaluate(self, lower: np.ndarray, upper: np.ndarray, trace: bool = False,
                 keep: bool = False) -> IntervalResult:
        """Bounds over B boxes: ``lower``, ``upper`` of shape (B, number of variables).

        Undefined values propagate as NaN through every node, so a box failed iff
        an output is NaN; ``trace=True`` also finds the first failing node of each
        box, ``keep=True`` keeps every node's bounds too (for messages).
        """
        trace = trace or keep
        lower = np.asarray(lower, dtype=float)
        upper = np.asarray(upper, dtype=float)
        boxes = lower.shape[0]
        g = self.graph
        values: dict[int, iv.Interval] = {}
        kept = {} if keep else None
        failed = np.full(boxes, -1, dtype=np.int64)
        for position, n in enumerate(self.order):
            op = g.ops[n]
            if op == "const":
                value = np.full(boxes, g.values[n])
                lo, hi = value, value
            elif op == "var":
                k = int(g.values[n])
                lo, hi = lower[:, k], upper[:, k]
            else:
                arguments = [values[a] for a in g.args[n]]
                lo, hi = self._apply(n, op, arguments)
                if trace:
                    incoming = np.zeros(boxes, dtype=bool)
                    for a_lo, a_hi in arguments:
                        incoming |= np.isnan(a_lo) | np.isnan(a_hi)
                    new = (np.isnan(lo) | np.isnan(hi)) & ~incoming & (failed < 0)
                    failed[new] = n
            values[n] = (lo, hi)
            if kept is not None:
                kept[n] = (lo, hi)
            for released in self._release.get(position, ()):
                if released not in self._outputs:
                    values.pop(released, None)
        out_lo = np.stack([values[o][0] for o in self.outputs], axis=1)
        out_hi = np.stack([values[o][1] for o in self.outputs], axis=1)
        if not trace:
            undefined = np.isnan(out_lo).any(axis=1) | np.isnan(out_hi).any(axis=1)
            failed[undefined] = UNTRACED
        return IntervalResult(out_lo, out_hi, failed, kept)

    def _apply(self, n: int, op: str, arguments: list) -> iv.Interval:
        if op == "add":
            result = arguments[0]
            for other in arguments[1:]:
                result = iv.add(result, other)
            return result
        if op == "mul":
            factors = self.graph.args[n]
            constant = self.graph.ops[factors[0]] == "const"  # the graph puts it first
            result = arguments[1] if constant else arguments[0]
            for other in arguments[2 if constant else 1:]:
                result = iv.multiply(result, other)
            return iv.scale(self.graph.values[factors[0]], result) if constant else result
        if op == "pow":
            return self._power(n, arguments)
        if op in _UNARY:
            return _UNARY[op](arguments[0])
        if op in _BINARY:
            return _BINARY[op](arguments[0], arguments[1])
        if op == "maxsel":
            return iv.select_larger(*arguments)
        return iv.select_smaller(*arguments)  # minsel: SUPPORTED is closed

    def _power(self, n: int, arguments: list) -> iv.Interval:
        exponent_node = self.graph.args[n][1]
        if self.graph.ops[exponent_node] == "const":
            p = self.graph.values[exponent_node]
            if p == int(p):
                return iv.power_integer(arguments[0], int(p))
            return iv.power_real(arguments[0], p)
        return iv.power(arguments[0], arguments[1])
