r"""Drake Expressions as one graph of operations: each tree walked once, common parts once.

``ExpressionGraph`` holds numbered nodes ``(op, args, value)`` in topological
order (children before parents). :meth:`ExpressionGraph.add_expression` walks
a ``pydrake.symbolic.Expression`` with ``Expression.Unapply()`` (iteratively,
so deep trees do not hit Python's recursion limit) and returns the node of its
root; structurally equal subexpressions of all the expressions added become one
node (hash-consing on ``(op, child nodes, value)``), so a compiled evaluator
computes them once and the interval evaluator bounds them once.

Operations (``OPS``): ``const`` (value), ``var`` (value = index into
``variables``), n-ary ``add`` and ``mul``, ``div``, ``pow``, ``atan2``, ``min``,
``max``, the unary functions of Drake (``sin`` ... ``floor``), ``ite``
(if_then_else) with the comparisons and connectives of its condition, and three
that only derivatives create: ``sign`` (d|a| = sign(a) da) and ``maxsel`` /
``minsel`` (d max(a, b) = da where a > b, db where a < b).

:meth:`ExpressionGraph.derivative` is forward-mode symbolic differentiation
on the graph, with structural zeros folded, so that D_j f_i is exactly 0 where
f_i does not depend on x_j.
"""

from __future__ import annotations

import operator
from collections.abc import Mapping, Sequence
from functools import reduce

import pydrake.symbolic as sym
from pydrake.symbolic import Expression, ExpressionKind, Formula, FormulaKind, Variable

from systems.errors import UnsupportedExpressionError

UNARY = ("sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh", "exp", "log",
         "sqrt", "abs", "ceil", "floor", "sign")
BINARY = ("div", "pow", "atan2", "min", "max")
COMPARISONS = {"lt": "<", "le": "<=", "gt": ">", "ge": ">=", "eq": "==", "ne": "!="}
OPS = ("const", "var", "add", "mul", *UNARY, *BINARY, "maxsel", "minsel", "ite",
       *COMPARISONS, "and", "or", "not", "true", "false")
_LOGICAL = frozenset({*COMPARISONS, "and", "or", "not", "true", "false"})

_EXPRESSION_OPS = {
    ExpressionKind.Add: "add", ExpressionKind.Mul: "mul", ExpressionKind.Div: "div",
    ExpressionKind.Pow: "pow", ExpressionKind.Atan2: "atan2", ExpressionKind.Min: "min",
    ExpressionKind.Max: "max", ExpressionKind.IfThenElse: "ite",
    **{getattr(ExpressionKind, name.capitalize()): name for name in UNARY if name != "sign"},
}
_FORMULA_OPS = {
    FormulaKind.Lt: "lt", FormulaKind.Leq: "le", FormulaKind.Gt: "gt", FormulaKind.Geq: "ge",
    FormulaKind.Eq: "eq", FormulaKind.Neq: "ne", FormulaKind.And: "and", FormulaKind.Or: "or",
    FormulaKind.Not: "not",
}


class ExpressionGraph:
    """Nodes of one or more expressions over ``variables``, common subexpressions shared.

    Parameters
    ----------
    variables : sequence of pydrake.symbolic.Variable
        The only variables the expressions may contain (e.g. x then u).
    names : sequence of str, optional
        How messages and :meth:`describe` print them (default: the variables' names).
    """

    def __init__(self, variables: Sequence[Variable], names: Sequence[str] | None = None):
        self.variables = tuple(variables)
        self.names = (list(names) if names is not None
                      else [v.get_name() for v in self.variables])
        self._index = {v.get_id(): i for i, v in enumerate(self.variables)}
        self.ops: list[str] = []
        self.args: list[tuple[int, ...]] = []
        self.values: list[float] = []
        self.depends: list[int] = []  # bit k set: the node depends on variables[k]
        self._key: dict[tuple, int] = {}
        self._derivatives: dict[int, dict[int, int]] = {}
        self.zero = self.constant(0.0)
        self.one = self.constant(1.0)

    # -- building ----------------------------------------------------------------

    def node(self, op: str, args: Sequence[int] = (), value: float = 0.0) -> int:
        """The node ``(op, args, value)``, created once (hash-consing)."""
        args = tuple(int(a) for a in args)
        key = (op, args, float(value))
        found = self._key.get(key)
        if found is not None:
            return found
        self.ops.append(op)
        self.args.append(args)
        self.values.append(float(value))
        mask = 1 << int(value) if op == "var" else 0
        for a in args:
            mask |= self.depends[a]
        self.depends.append(mask)
        self._key[key] = len(self.ops) - 1
        return len(self.ops) - 1

    def find(self, op: str, args: Sequence[int] = (), value: float = 0.0) -> int | None:
        """The node ``(op, args, value)`` if it exists, else None (creates nothing)."""
        return self._key.get((op, tuple(int(a) for a in args), float(value)))

    def constant(self, value: float) -> int:
        return self.node("const", (), float(value))

    def is_constant(self, node: int, value: float | None = None) -> bool:
        return self.ops[node] == "const" and (value is None or self.values[node] == value)

    def add(self, *terms: int) -> int:
        """Sum with constants folded and zeros dropped."""
        constant = sum(self.values[t] for t in terms if self.ops[t] == "const")
        rest = [t for t in terms if self.ops[t] != "const"]
        if constant != 0.0:
            rest.insert(0, self.constant(constant))
        if not rest:
            return self.zero
        return rest[0] if len(rest) == 1 else self.node("add", rest)

    def mul(self, *factors: int) -> int:
        """Product with constants folded; 0 if a factor is the constant 0."""
        constant = 1.0
        for f in factors:
            if self.ops[f] == "const":
                constant *= self.values[f]
        if constant == 0.0:
            return self.zero
        rest = [f for f in factors if self.ops[f] != "const"]
        if constant != 1.0:
            rest.insert(0, self.constant(constant))
        if not rest:
            return self.one
        return rest[0] if len(rest) == 1 else self.node("mul", rest)

    def div(self, a: int, b: int) -> int:
        """a / b; kept as a division (not a * (1/b)) so that evaluation rounds as written."""
        if self.is_constant(a, 0.0):
            return self.zero
        if self.is_constant(b, 1.0):
            return a
        if self.is_constant(a) and self.is_constant(b) and self.values[b] != 0.0:
            return self.constant(self.values[a] / self.values[b])
        return self.node("div", (a, b))

    def power(self, base: int, exponent: float) -> int:
        if exponent == 0.0:
            return self.one
        if exponent == 1.0:
            return base
        return self.node("pow", (base, self.constant(exponent)))

    def apply(self, op: str, *args: int) -> int:
        return self.node(op, args)

    # -- from Drake ----------------------------------------------------------------

    def add_expression(self, expression) -> int:
        """The node of a Drake Expression (or a float), walking its tree once."""
        if isinstance(expression, Variable):
            expression = Expression(expression)
        if not isinstance(expression, Expression | Formula):
            return self.constant(float(expression))
        stack = [_Frame(expression)]
        while True:
            frame = stack[-1]
            if frame.op is None:
                leaf = self._leaf(frame.item)
                if leaf is None:
                    frame.op, frame.operands = self._operation(frame.item)
                else:
                    stack.pop()
                    if not stack:
                        return leaf
                    stack[-1].built.append(leaf)
                    continue
            if frame.position < len(frame.operands):
                operand = frame.operands[frame.position]
                frame.position += 1
                if isinstance(operand, Expression | Formula):
                    stack.append(_Frame(operand))
                else:
                    frame.built.append(self.constant(float(operand)))
                continue
            stack.pop()
            built = self._combine(frame.op, frame.built)
            if not stack:
                return built
            stack[-1].built.append(built)

    def _leaf(self, item) -> int | None:
        if isinstance(item, Formula):
            kind = item.get_kind()
            if kind == FormulaKind.True_:
                return self.node("true")
            if kind == FormulaKind.False_:
                return self.node("false")
            if kind not in _FORMULA_OPS:
                raise UnsupportedExpressionError(
                    f"the formula {item} ({kind.name}) is not supported; use comparisons, "
                    "and, or, not", str(item))
            return None
        kind = item.get_kind()
        if kind == ExpressionKind.Constant:
            return self.constant(item.Evaluate())
        if kind == ExpressionKind.Var:
            variable = item.Unapply()[1][0]
            index = self._index.get(variable.get_id())
            if index is None:
                names = ", ".join(v.get_name() for v in self.variables)
                raise UnsupportedExpressionError(
                    f"the expression uses the variable {variable.get_name()!r}, which is none "
                    f"of the plant's variables ({names}); substitute a value for it",
                    variable.get_name())
            return self.node("var", (), index)
        if kind not in _EXPRESSION_OPS:
            raise UnsupportedExpressionError(
                f"the expression {item} ({kind.name}) is not supported by the plant "
                "constructors", str(item))
        return None

    @staticmethod
    def _operation(item) -> tuple[str, list]:
        kind = item.get_kind()
        op = _FORMULA_OPS[kind] if isinstance(item, Formula) else _EXPRESSION_OPS[kind]
        return op, list(item.Unapply()[1])

    def _combine(self, op: str, built: list[int]) -> int:
        if op == "add":
            return self.add(*built)
        if op == "mul":
            return self.mul(*built)
        if op == "pow" and self.is_constant(built[1]):
            return self.power(built[0], self.values[built[1]])
        return self.node(op, built)

    # -- derivatives -------------------------------------------------------------

    def derivative(self, node: int, variable: int) -> int:
        """The node of d(node)/d(variables[variable]) (forward mode, memoized per variable).

        Raises UnsupportedExpressionError for ceil, floor and if_then_else of an
        argument or condition that depends on the variable (not differentiable).
        """
        memo = self._derivatives.setdefault(int(variable), {})
        bit = 1 << int(variable)
        pending = [n for n in self.reachable([node]) if self.depends[n] & bit and n not in memo]
        for n in pending:  # topological order: children first
            memo[n] = self._derivative_of(n, int(variable), memo)
        return memo.get(node, self.zero)

    def _derivative_of(self, n: int, variable: int, memo: dict[int, int]) -> int:
        op, args = self.ops[n], self.args[n]
        d = [memo.get(a, self.zero) for a in args]
        if op == "var":
            return self.one
        if op in _LOGICAL:
            return self.zero  # a condition: only its if_then_else asks, and refuses below
        if op == "ite" and not self.depends[args[0]] & (1 << variable):
            return self.node("ite", (args[0], d[1], d[2]))
        if op == "add":
            return self.add(*d)
        if op == "mul":
            terms = [self.mul(*args[:k], d[k], *args[k + 1:]) for k in range(len(args))]
            return self.add(*terms)
        if op in _CHAIN:
            return self.mul(_CHAIN[op](self, args[0], n), d[0])
        if op == "div":
            a, b = args
            quotient = self.div(d[0], b)
            if d[1] == self.zero:
                return quotient
            correction = self.div(self.mul(a, d[1]), self.power(b, 2.0))
            return self.add(quotient, self.mul(self.constant(-1.0), correction))
        if op == "pow":
            return self._derivative_of_power(n, args, d)
        if op == "atan2":
            y, x = args
            numerator = self.add(self.mul(x, d[0]), self.mul(self.constant(-1.0), y, d[1]))
            return self.div(numerator, self.add(self.power(x, 2.0), self.power(y, 2.0)))
        if op in ("max", "min"):
            return self.node("maxsel" if op == "max" else "minsel", (args[0], args[1], d[0], d[1]))
        what = {"ite": "an if_then_else whose condition depends on it (f may jump)",
                "ceil": "ceil of an argument that depends on it (f jumps)",
                "floor": "floor of an argument that depends on it (f jumps)"}.get(op, op)
        raise UnsupportedExpressionError(
            f"{self.describe(n)} is not differentiable in {self.names[variable]}: {what}",
            self.describe(n))

    def _derivative_of_power(self, n: int, args: tuple[int, ...], d: list[int]) -> int:
        base, exponent = args
        if self.is_constant(exponent):
            p = self.values[exponent]
            return self.mul(self.constant(p), self.power(base, p - 1.0), d[0])
        # d a^b = a^b (db log a + b da / a)
        inner = self.add(self.mul(d[1], self.apply("log", base)), self.div(self.mul(exponent, d[0]),
                                                                           base))
        return self.mul(n, inner)

    # -- reading -------------------------------------------------------------------

    def reachable(self, roots: Sequence[int]) -> list[int]:
        """The nodes the roots depend on, in topological order."""
        seen = set()
        stack = list(roots)
        while stack:
            n = stack.pop()
            if n in seen:
                continue
            seen.add(n)
            stack.extend(self.args[n])
        return sorted(seen)

    def describe(self, node: int, names: Sequence[str] | None = None, limit: int = 240) -> str:
        """The subexpression at ``node`` as text, variables by ``names``; cut at ``limit``."""
        names = list(names) if names is not None else self.names
        text: dict[int, str] = {}
        for n in self.reachable([node]):
            text[n] = _cut(_format(self.ops[n], [text[a] for a in self.args[n]],
                                   self.values[n], names), limit)
        return text[node]


    def to_expression(self, node: int, leaves: Mapping[int, Expression] | None = None):
        """The Drake Expression (or Formula) of ``node``; ``leaves`` replace the given nodes."""
        leaves = dict(leaves or {})
        built: dict[int, object] = {}
        for n in self.reachable([node]):
            if n in leaves:
                built[n] = leaves[n]
                continue
            built[n] = _rebuild(self.ops[n], [built[a] for a in self.args[n]], self.values[n],
                                self.variables)
        return built[node]


def _rebuild(op: str, a: list, value: float, variables: Sequence[Variable]):
    if op == "const":
        return Expression(value)
    if op == "var":
        return Expression(variables[int(value)])
    if op == "add":
        return reduce(operator.add, a)
    if op == "mul":
        return reduce(operator.mul, a)
    if op == "div":
        return a[0] / a[1]
    if op in COMPARISONS:
        return getattr(operator, op)(a[0], a[1])
    if op in ("and", "or"):
        return reduce(getattr(sym, f"logical_{op}"), a)
    if op == "not":
        return sym.logical_not(a[0])
    if op in ("true", "false"):
        return Formula.True_() if op == "true" else Formula.False_()
    if op == "sign":
        return sym.if_then_else(a[0] > 0, Expression(1.0),
                                sym.if_then_else(a[0] < 0, Expression(-1.0), Expression(0.0)))
    if op in ("maxsel", "minsel"):
        condition = a[0] > a[1] if op == "maxsel" else a[0] < a[1]
        return sym.if_then_else(condition, a[2], a[3])
    if op == "ite":
        return sym.if_then_else(a[0], a[1], a[2])
    return getattr(sym, op)(*a)  # pow, atan2, min, max and the unary functions


class _Frame:
    __slots__ = ("item", "op", "operands", "position", "built")

    def __init__(self, item):
        self.item = item
        self.op = None
        self.operands: list = []
        self.position = 0
        self.built: list[int] = []


def _neg(g: ExpressionGraph, node: int) -> int:
    return g.mul(g.constant(-1.0), node)


_CHAIN = {
    # d op(a) / da, from the argument a and the node n = op(a)
    "sin": lambda g, a, n: g.apply("cos", a),
    "cos": lambda g, a, n: _neg(g, g.apply("sin", a)),
    "tan": lambda g, a, n: g.power(g.apply("cos", a), -2.0),
    "exp": lambda g, a, n: n,
    "log": lambda g, a, n: g.power(a, -1.0),
    "sqrt": lambda g, a, n: g.div(g.constant(0.5), n),
    "abs": lambda g, a, n: g.apply("sign", a),
    "tanh": lambda g, a, n: g.add(g.one, _neg(g, g.power(n, 2.0))),
    "sinh": lambda g, a, n: g.apply("cosh", a),
    "cosh": lambda g, a, n: g.apply("sinh", a),
    "atan": lambda g, a, n: g.power(g.add(g.one, g.power(a, 2.0)), -1.0),
    "asin": lambda g, a, n: g.power(g.add(g.one, _neg(g, g.power(a, 2.0))), -0.5),
    "acos": lambda g, a, n: _neg(g, g.power(g.add(g.one, _neg(g, g.power(a, 2.0))), -0.5)),
}


def _format(op: str, a: list[str], value: float, names: list[str]) -> str:
    if op == "const":
        return repr(value) if value >= 0 else f"({value!r})"
    if op == "var":
        return names[int(value)]
    if op in ("add", "mul"):
        return "(" + (" + " if op == "add" else " * ").join(a) + ")"
    if op == "div":
        return f"({a[0]} / {a[1]})"
    if op in COMPARISONS:
        return f"({a[0]} {COMPARISONS[op]} {a[1]})"
    if op in ("and", "or"):
        return "(" + f" {op} ".join(a) + ")"
    if op in ("true", "false"):
        return op
    label = {"ite": "if_then_else"}.get(op, op)
    return f"{label}({', '.join(a)})"


def _cut(text: str, limit: int) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."
