r"""numpy code generated from a plant's symbolic vector field: f and its Jacobian at K points.

The plant's f(x, u) is a vector of Drake Expressions (``Plant.symbolic_dynamics``).
Drake differentiates it symbolically (``symbolic.Jacobian``), and this module
writes one Python function that evaluates

.. math::

    F[:, k] = f(x_k, u_k), \qquad
    J[:, :, k] = \Big[\frac{\partial f}{\partial x}\;\frac{\partial f}{\partial u}\Big](x_k, u_k),
    \qquad k = 0..K-1,

on (n, K) and (m, K) arrays, one numpy operation per distinct subexpression
(common subexpressions of f and of every Jacobian entry are computed once).
The transcriptions evaluate the dynamics at all knots and collocation points
of a program in one call, so the cost of an evaluation is a few hundred
numpy operations whatever N, instead of one Drake AutoDiff or Expression
evaluation per point.

Expressions this module does not translate (``if_then_else``, uninterpreted
functions) raise :class:`UnsupportedExpressionError`; the caller then falls
back to forward-mode derivatives (:mod:`systems.trajopt.dynamics`).
"""

from __future__ import annotations

import numpy as np
from pydrake.symbolic import Expression, ExpressionKind, Jacobian

from systems.errors import ToolkitError


class UnsupportedExpressionError(ToolkitError, ValueError):
    """A symbolic expression has a node that :func:`generate_source` cannot translate."""


_UNARY = {
    ExpressionKind.Sin: "np.sin", ExpressionKind.Cos: "np.cos", ExpressionKind.Tan: "np.tan",
    ExpressionKind.Asin: "np.arcsin", ExpressionKind.Acos: "np.arccos",
    ExpressionKind.Atan: "np.arctan", ExpressionKind.Sinh: "np.sinh",
    ExpressionKind.Cosh: "np.cosh", ExpressionKind.Tanh: "np.tanh", ExpressionKind.Exp: "np.exp",
    ExpressionKind.Log: "np.log", ExpressionKind.Sqrt: "np.sqrt", ExpressionKind.Abs: "np.abs",
    ExpressionKind.Floor: "np.floor", ExpressionKind.Ceil: "np.ceil",
}
_BINARY = {ExpressionKind.Atan2: "np.arctan2", ExpressionKind.Min: "np.minimum",
           ExpressionKind.Max: "np.maximum"}


class _Writer:
    """Emits one assignment per distinct subexpression (keyed by its printed form)."""

    def __init__(self, names: dict):
        self.names = names  # Variable id -> input name ("x0", "u1", ...)
        self.lines: list[str] = []
        self.seen: dict[str, str] = {}

    def constant(self, e: Expression):
        if e.get_kind() == ExpressionKind.Constant:
            return float(e.Evaluate())
        return None

    def emit(self, e: Expression) -> str:
        """The name (or literal) holding the value of ``e``."""
        kind = e.get_kind()
        if kind == ExpressionKind.Constant:
            return repr(float(e.Evaluate()))
        if kind == ExpressionKind.Var:
            _, (variable,) = e.Unapply()
            return self.names[variable.get_id()]
        key = f"{kind}:{e}"
        if key in self.seen:
            return self.seen[key]
        code = self._code(kind, e)
        name = f"t{len(self.seen)}"
        self.seen[key] = name
        self.lines.append(f"    {name} = {code}")
        return name

    def _term(self, value) -> str:
        if isinstance(value, float):
            return repr(value)
        return self.emit(value)

    def _code(self, kind, e: Expression) -> str:
        _, args = e.Unapply()
        if kind == ExpressionKind.Add:
            terms = [self._term(a) for a in args if not (isinstance(a, float) and a == 0.0)]
            return " + ".join(terms) if terms else "0.0"
        if kind == ExpressionKind.Mul:
            return " * ".join(f"({self._term(a)})" for a in args)
        if kind == ExpressionKind.Div:
            return f"({self.emit(args[0])}) / ({self.emit(args[1])})"
        if kind == ExpressionKind.Pow:
            base, exponent = self.emit(args[0]), self.constant(args[1])
            if exponent == 2.0:
                return f"({base}) * ({base})"
            if exponent is not None and exponent == int(exponent) and 0 < exponent <= 4:
                return " * ".join([f"({base})"] * int(exponent))
            power = repr(exponent) if exponent is not None else self.emit(args[1])
            return f"np.power({base}, {power})"
        if kind in _UNARY:
            return f"{_UNARY[kind]}({self.emit(args[0])})"
        if kind in _BINARY:
            return f"{_BINARY[kind]}({self.emit(args[0])}, {self.emit(args[1])})"
        raise UnsupportedExpressionError(
            f"cannot generate numpy code for a {kind} node ({e}); the forward-mode "
            "evaluator handles it instead")


def generate_source(x_vars, u_vars, f_exprs) -> tuple[str, np.ndarray]:
    """Python source of ``evaluate(X, U, F, J)`` and the structural sparsity of J.

    ``evaluate`` writes F (n, K) and the structurally nonzero entries of
    J (n, n + m, K), which the caller allocates zeroed. Returns the source and
    a boolean (n, n + m) mask of the entries it writes.
    """
    variables = list(x_vars) + list(u_vars)
    names = {v.get_id(): f"x{i}" for i, v in enumerate(x_vars)}
    names.update({v.get_id(): f"u{j}" for j, v in enumerate(u_vars)})
    writer = _Writer(names)
    jacobian = Jacobian(np.asarray(f_exprs), variables)
    body, mask = [], np.zeros(jacobian.shape, dtype=bool)
    for i, fi in enumerate(f_exprs):
        body.append(f"    F[{i}] = {writer.emit(fi)}")
        for j in range(len(variables)):
            entry = jacobian[i, j]
            if entry.get_kind() == ExpressionKind.Constant and float(entry.Evaluate()) == 0.0:
                continue
            mask[i, j] = True
            body.append(f"    J[{i}, {j}] = {writer.emit(entry)}")
    inputs = [f"    x{i} = X[{i}]" for i in range(len(x_vars))]
    inputs += [f"    u{j} = U[{j}]" for j in range(len(u_vars))]
    source = "\n".join(["def evaluate(X, U, F, J):"] + inputs + writer.lines + body
                       + ["    return F, J", ""])
    return source, mask


def compile_source(source: str):
    """The ``evaluate`` function of :func:`generate_source`'s output."""
    namespace = {"np": np}
    exec(compile(source, "<generated dynamics>", "exec"), namespace)  # noqa: S102 (our own code)
    return namespace["evaluate"]
