r"""A rational vector field multiplied through by its common denominator.

A mechanical plant solved by Cramer's rule (the acrobot: q'' = M(q)^-1 (tau - C q' - g))
has f_i = sum_k a_k / d(x) with one denominator d = det M(q) > 0. Its derivatives of order
five, which the Taylor remainder bounds, grow fast in 1/d; those of d f_i (polynomial in q',
trigonometric in q) do not. Since d > 0 on the certified box,

.. math::

    \dot V < 0 \iff d(x) \dot V = 2 (x - x_f)^T S \, (d f)(x, u) < 0 ,

so the stage-1 program may certify d V' in place of V' with the same S-procedure; the
remainder is then that of d f. ``cleared(e, d)`` rewrites d * e without the division by d:
d (a / d) = a, d (t_1 + t_2) = d t_1 + d t_2, d (c a (b / d)) = c a b, and d e for a term
with no division by d. ``common_denominator`` finds the one denominator of a field (None
when it has no division, or divisions by different expressions).
"""

from __future__ import annotations

from pydrake.symbolic import Expression, ExpressionKind

from systems.certificates.taylor_model import as_expression


def _divisions(expression: Expression, found: list) -> None:
    kind = expression.get_kind()
    if kind in (ExpressionKind.Constant, ExpressionKind.Var):
        return
    arguments = expression.Unapply()[1]
    if kind == ExpressionKind.Div:
        found.append(arguments[1])
    for argument in arguments:
        if isinstance(argument, Expression):
            _divisions(argument, found)


def common_denominator(field) -> Expression | None:
    """The one denominator of every division in ``field`` (None: none, or several)."""
    found: list = []
    for e in field:
        _divisions(as_expression(e), found)
    if not found:
        return None
    first = found[0]
    return first if all(d.EqualTo(first) for d in found[1:]) else None


def _contains(expression: Expression, denominator: Expression) -> bool:
    found: list = []
    _divisions(expression, found)
    return any(d.EqualTo(denominator) for d in found)


def cleared(expression, denominator: Expression) -> Expression:
    """d * e without the division by d (module docstring).

    Raises ValueError when d sits where the rules do not reach it (inside a sin, a power, a
    numerator of another division): then the field is not of the form sum_k a_k / d.
    """
    expression = as_expression(expression)
    if not _contains(expression, denominator):
        return denominator * expression
    kind = expression.get_kind()
    arguments = expression.Unapply()[1]
    if kind == ExpressionKind.Div and arguments[1].EqualTo(denominator):
        if _contains(arguments[0], denominator):
            raise ValueError("a numerator divides by the denominator again")
        return arguments[0]
    if kind == ExpressionKind.Add:
        return sum((cleared(a, denominator) for a in arguments), Expression(0.0))
    if kind == ExpressionKind.Mul:
        inside = [i for i, a in enumerate(arguments)
                  if isinstance(a, Expression) and _contains(a, denominator)]
        if len(inside) != 1:
            raise ValueError("a product divides by the denominator more than once")
        product = Expression(1.0)
        for i, a in enumerate(arguments):
            product = product * (cleared(a, denominator) if i == inside[0] else as_expression(a))
        return product
    raise ValueError(f"the denominator appears under {kind.name}")
