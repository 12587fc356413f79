"""The size guard of the symbolic route: how large a plant's Expressions are, measured cheaply.

Every symbolic stage walks f's Expression trees (the compiled evaluator, the code generator
and its symbolic Jacobian, the derived growth bound, Drake's SymbolicVectorSystem), at a
cost that grows with the number of tree nodes counted with repetition (the printed size).
Models built by hand from a MultibodyPlant (M(q)^{-1} by Cramer's rule beyond three
velocities) reach millions of nodes per component, and then every stage stalls.
:func:`expression_size` counts the nodes of f's trees, stopping at ``limit + 1`` so that
measuring never costs more than the limit; :func:`check_expression_size` refuses f above
:data:`MAX_EXPRESSION_NODES` with an :class:`~systems.errors.ExpressionSizeError` that says
so and names the fix (the numeric route, which evaluates a MultibodyPlant by Drake).
"""

from __future__ import annotations

from pydrake.symbolic import Expression, Formula, Variable

from systems.errors import ExpressionSizeError

MAX_EXPRESSION_NODES = 20_000
"""Largest f (tree nodes of all n components, with repetition) the symbolic route accepts.

The toolkit's symbolic plants stay far below it (the acrobot of Acrobot.urdf and the cart
with a double pendulum have a few thousand); a 4-link arm solved by Cramer's rule exceeds
it many times over."""


def expression_size(expressions, limit: int | None = None) -> int:
    """Tree nodes of ``expressions`` counted with repetition, at most ``limit + 1``
    (default limit :data:`MAX_EXPRESSION_NODES`)."""
    limit = MAX_EXPRESSION_NODES if limit is None else int(limit)
    expressions = list(expressions)
    stack = [e for e in expressions if isinstance(e, Expression | Formula | Variable)]
    count = len(expressions) - len(stack)  # constants: one node each
    while stack and count <= limit:
        item = stack.pop()
        count += 1
        if isinstance(item, Variable):
            continue
        _, arguments = item.Unapply()
        stack.extend(a for a in arguments if isinstance(a, Expression | Formula))
        count += sum(1 for a in arguments if not isinstance(a, Expression | Formula))
    return min(count, limit + 1)


def check_expression_size(expressions, name: str, limit: int | None = None) -> int:
    """The size of f; ExpressionSizeError when it exceeds ``limit`` (default
    :data:`MAX_EXPRESSION_NODES`; module docstring)."""
    limit = MAX_EXPRESSION_NODES if limit is None else int(limit)
    size = expression_size(expressions, limit)
    if size > limit:
        raise ExpressionSizeError(
            f"{name}: f(x, u) has more than {limit} expression nodes (tree size, measured "
            "before any stage walks it); the symbolic route's stages (code generation, "
            "symbolic Jacobians, SymbolicVectorSystem) would stall on it. For a "
            "MultibodyPlant pass the model to Plant.from_multibody(model, route='numeric') "
            "(Drake evaluates f and its derivatives); otherwise write f(x, u) as a Python "
            "function without expanding the matrix inverse", source=name, nodes=size,
            limit=limit)
    return size
