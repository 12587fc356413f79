r"""A vector field compiled from Drake Expressions into one Python function.

:func:`generate_source` turns nodes of an :class:`ExpressionGraph` into the
source of one function. A node used once is written inside its user's
expression, a node used more often (a common subexpression) is computed once
into a temporary; e.g. for SCOTS's vehicle

.. code-block:: python

    def vector_field(x, u):
        t5 = np.tan(u[1])
        t8 = np.arctan((t5 / 2.0))
        t9 = (x[2] + t8)
        t12 = np.cos(t8)
        return [((u[0] * np.cos(t9)) / t12), ((u[0] * np.sin(t9)) / t12), (u[0] * t5)]

The same text runs in two namespaces:

- *numpy*: ``np`` is numpy and ``minimum``, ``maximum``, ``where``, ``sign``,
  ``power``, ``logical_and/or/not`` are numpy's. ``x[i]`` may be floats or
  arrays of N points: this is the vectorized evaluator behind
  ``Plant.f_batch`` (nothing is evaluated point by point);
- *generic*: the same names dispatch on the scalar type, so the function also
  takes AutoDiffXd and symbolic Expressions (numpy's ``np.sin`` already does;
  ``minimum`` on Expressions becomes ``pydrake.symbolic.min``, ``where`` on a
  Formula ``if_then_else``). This is ``Plant.vector_field``.

The text uses numpy functions and arithmetic only, no Drake: it is the
starting point for a compiled (e.g. numba) kernel, which this module does not
build. :class:`CompiledVectorField` keeps the text, so it pickles as text and
is rebuilt in worker processes (Expressions themselves do not pickle).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pydrake.math as drake_math
import pydrake.symbolic as sym
from pydrake.autodiffutils import AutoDiffXd

from systems.plants.expression_graph import COMPARISONS, ExpressionGraph

_FUNCTIONS = {"sin": "np.sin", "cos": "np.cos", "tan": "np.tan", "asin": "np.arcsin",
              "acos": "np.arccos", "atan": "np.arctan", "sinh": "np.sinh", "cosh": "np.cosh",
              "tanh": "np.tanh", "exp": "np.exp", "log": "np.log", "sqrt": "np.sqrt",
              "abs": "abs", "ceil": "np.ceil", "floor": "np.floor", "sign": "sign",
              "atan2": "np.arctan2", "min": "minimum", "max": "maximum"}


def _literal(value: float) -> str:
    if math.isinf(value):
        return "np.inf" if value > 0 else "(-np.inf)"
    text = repr(float(value))
    return text if value >= 0 else f"({text})"


def _statement(op: str, a: list[str], value: float) -> str:
    if op == "add":
        return "(" + " + ".join(a) + ")"
    if op == "mul":
        return "(" + " * ".join(a) + ")"
    if op == "div":
        return f"({a[0]} / {a[1]})"
    if op == "pow":
        return f"({a[0]} ** {a[1]})"
    if op == "power":
        return f"power({a[0]}, {a[1]})"
    if op in _FUNCTIONS:
        return f"{_FUNCTIONS[op]}({', '.join(a)})"
    if op in ("maxsel", "minsel"):
        relation = ">" if op == "maxsel" else "<"
        return f"where({a[0]} {relation} {a[1]}, {a[2]}, {a[3]})"
    if op == "ite":
        return f"where({a[0]}, {a[1]}, {a[2]})"
    if op in COMPARISONS:
        return f"({a[0]} {COMPARISONS[op]} {a[1]})"
    if op == "not":
        return f"logical_not({a[0]})"
    if op in ("and", "or"):
        text = a[0]
        for other in a[1:]:
            text = f"logical_{op}({text}, {other})"
        return text
    if op in ("true", "false"):
        return op.capitalize()
    raise ValueError(f"generate_source: no code for op {op!r}")  # internal: OPS is closed


MAX_INLINE_DEPTH = 40
"""Deepest nesting of inlined operations before a temporary (Python's parser limits nesting)."""


def generate_source(graph: ExpressionGraph, outputs: Sequence[int], arguments: Sequence[str],
                    name: str = "vector_field") -> str:
    """Source of ``def name(<arguments>)`` returning the list of the ``outputs`` nodes.

    ``graph.variables[k]`` is read as the text ``arguments[k]``, e.g. ``["x[0]", "x[1]",
    "u[0]"]``; the signature comes from the distinct names before the brackets. A
    node used once is written inside its user's expression (so that numpy can reuse
    the temporary array in place), a node used more often is assigned once to
    ``t<node>``. Sums and products start with such an inline operand (then
    constants last), so that numpy can reuse its array for the rest.
    """
    parameters = list(dict.fromkeys(a.split("[")[0] for a in arguments))
    order = graph.reachable(list(outputs))
    uses = dict.fromkeys(order, 0)
    for n in order:
        for a in graph.args[n]:
            uses[a] += 1
    for o in outputs:
        uses[o] += 1
    text: dict[int, str] = {}
    depth: dict[int, int] = {}
    fresh: dict[int, bool] = {}  # nodes written inline: their value is a new temporary
    lines = [f"def {name}({', '.join(parameters)}):"]
    for n in order:
        op = graph.ops[n]
        if op == "const":
            text[n], depth[n] = _literal(graph.values[n]), 0
            continue
        if op == "var":
            text[n], depth[n] = arguments[int(graph.values[n])], 0
            continue
        if op == "pow" and graph.ops[graph.args[n][1]] != "const":
            op = "power"  # a variable exponent: AutoDiffXd has no a ** b, see _generic_power
        operands = list(graph.args[n])
        if op in ("add", "mul"):
            # A fresh temporary first: numpy then adds or multiplies the rest in place.
            operands.sort(key=lambda a: 2 if graph.ops[a] == "const" else int(fresh.get(a) is None))
        text[n] = _statement(op, [text[a] for a in operands], 0.0)
        depth[n] = 1 + max((depth[a] for a in graph.args[n]), default=0)
        fresh[n] = True
        if uses[n] > 1 or depth[n] > MAX_INLINE_DEPTH:
            lines.append(f"    t{n} = {text[n]}")
            text[n], depth[n] = f"t{n}", 0
            del fresh[n]
    lines.append(f"    return [{', '.join(text[o] for o in outputs)}]")
    return "\n".join(lines) + "\n"


# -- the two namespaces ------------------------------------------------------------------


def _is_symbolic(*values) -> bool:
    return any(isinstance(v, sym.Expression | sym.Variable | sym.Formula) for v in values)


def _is_array(*values) -> bool:
    return any(isinstance(v, np.ndarray) and v.dtype != object for v in values)


def _expression(value):
    return value if isinstance(value, sym.Expression) else sym.Expression(value)


def _generic_minimum(a, b):
    return np.minimum(a, b) if _is_array(a, b) else drake_math.min(a, b)


def _generic_maximum(a, b):
    return np.maximum(a, b) if _is_array(a, b) else drake_math.max(a, b)


def _generic_power(a, b):
    """a ** b; AutoDiffXd only takes float exponents, so a ** b = exp(b log a) there."""
    if isinstance(a, AutoDiffXd) or isinstance(b, AutoDiffXd):
        return np.exp(b * np.log(a))
    return a ** b


def _generic_where(condition, a, b):
    if isinstance(condition, sym.Formula):
        return sym.if_then_else(condition, _expression(a), _expression(b))
    if _is_array(condition, a, b):
        return np.where(condition, a, b)
    return a if condition else b


def _generic_sign(a):
    if _is_symbolic(a):
        return sym.if_then_else(a > 0, sym.Expression(1.0),
                                sym.if_then_else(a < 0, sym.Expression(-1.0),
                                                 sym.Expression(0.0)))
    if _is_array(a) or isinstance(a, float | int):
        return np.sign(a)
    value = a.value()  # AutoDiffXd: piecewise constant, derivative 0
    return float(np.sign(value))


def _generic_logical(numpy_function, symbolic_function, python_function):
    def logical(*values):
        if _is_symbolic(*values):
            return symbolic_function(*values)
        if _is_array(*values):
            return numpy_function(*values)
        return python_function(*values)
    return logical


NUMPY_NAMESPACE = {"np": np, "minimum": np.minimum, "maximum": np.maximum, "where": np.where,
                   "power": np.power,
                   "sign": np.sign, "logical_and": np.logical_and, "logical_or": np.logical_or,
                   "logical_not": np.logical_not}
"""What the generated names mean for float scalars and arrays (and for numba)."""

GENERIC_NAMESPACE = {
    "np": np, "minimum": _generic_minimum, "maximum": _generic_maximum, "where": _generic_where,
    "power": _generic_power,
    "sign": _generic_sign,
    "logical_and": _generic_logical(np.logical_and, sym.logical_and, lambda a, b: a and b),
    "logical_or": _generic_logical(np.logical_or, sym.logical_or, lambda a, b: a or b),
    "logical_not": _generic_logical(np.logical_not, sym.logical_not, lambda a: not a),
}
"""The same names, dispatching on float, array, AutoDiffXd and Expression arguments."""


def compile_source(source: str, name: str, namespace: dict):
    """The function ``name`` defined by ``source``, its globals a copy of ``namespace``."""
    scope = dict(namespace)
    exec(compile(source, f"<compiled {name}>", "exec"), scope)  # noqa: S102 - our own text
    return scope[name]


class CompiledVectorField:
    """f(x, u) compiled from Expressions, callable on floats, arrays, AutoDiffXd, Expressions.

    Parameters
    ----------
    source : str
        Text of ``def vector_field(x, u)`` (see :func:`generate_source`).
    n, m : int
        Number of states and inputs.

    Calling the object evaluates the generic function; :attr:`batch` is the
    numpy function (float arrays only, fastest); :attr:`source` is the text.
    """

    def __init__(self, source: str, n: int, m: int):
        self.source = str(source)
        self.n = int(n)
        self.m = int(m)
        self._generic = compile_source(self.source, "vector_field", GENERIC_NAMESPACE)
        self.batch = compile_source(self.source, "vector_field", NUMPY_NAMESPACE)

    @classmethod
    def from_expressions(cls, x_vars, u_vars, expressions) -> CompiledVectorField:
        """Compile f_i(x, u) (Drake Expressions over the variables x_vars, u_vars)."""
        x_vars, u_vars = list(x_vars), list(u_vars)
        graph = ExpressionGraph(x_vars + u_vars)
        outputs = [graph.add_expression(e) for e in expressions]
        arguments = [f"x[{i}]" for i in range(len(x_vars))] + [f"u[{j}]"
                                                               for j in range(len(u_vars))]
        if not u_vars:
            arguments.append("u[0]")  # keeps the signature (x, u) for m = 0
        return cls(generate_source(graph, outputs, arguments), len(x_vars), len(u_vars))

    def __call__(self, x, u):
        # numpy's object loops over Drake scalars raise stale floating-point flags.
        with np.errstate(invalid="ignore"):
            return self._generic(x, u)

    def __reduce__(self):
        return (CompiledVectorField, (self.source, self.n, self.m))

    def __repr__(self) -> str:
        lines = self.source.count("\n") - 2
        return f"CompiledVectorField(n={self.n}, m={self.m}, {lines} assignments)"
