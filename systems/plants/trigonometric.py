r"""Trigonometric polynomials in a normal form modulo sin^2 + cos^2 = 1.

A MultibodyPlant's M(q), bias and generalized forces come out of Drake as
polynomials in sin(q_k), cos(q_k) (revolute joints), the other positions and
the velocities, written in world coordinates, e.g. the acrobot's

.. math::

    M_{12} = 1.33 - (s_1 s_2 - c_1 c_2) c_1 + (s_1 c_2 + s_2 c_1) s_1 \;=\; 1.33 + c_2 .

Equal quantities then look different, which makes interval bounds loose and
can make a determinant that is positive everywhere look as if it could vanish.
:func:`reduce_trigonometric` substitutes s_k, c_k for sin(q_k), cos(q_k),
expands the polynomial and replaces every c_k^p (p >= 2) by
c_k^(p mod 2) (1 - s_k^2)^(p div 2). Each monomial then has degree <= 1 in
each c_k, which is a normal form: two trigonometric polynomials are equal for
all q iff their normal forms are equal (the reduction is exact arithmetic on
polynomials; coefficients are floats, so "equal" is up to their rounding).
An expression that is not polynomial in these terms is returned unchanged.
Coefficients below ``ROUND_OFF`` (1e-12) times a polynomial's largest are
dropped as the round-off of cancellations in Drake's floating-point
kinematics (``Plant.from_multibody`` then checks the result against the
MultibodyPlant itself).
"""

from __future__ import annotations

from collections.abc import Sequence

import pydrake.symbolic as sym
from pydrake.symbolic import Expression, Polynomial, Variable

from systems.plants.expression_graph import ExpressionGraph

ROUND_OFF = 1e-12
"""Coefficients below this fraction of a polynomial's largest are round-off (dropped)."""


def reduce_trigonometric(expression, angles: Sequence[Variable]) -> Expression:
    """``expression`` in the normal form above, over the angle variables ``angles``."""
    if not isinstance(expression, Expression):
        expression = Expression(expression)
    variables = list(expression.GetVariables())
    index = {v.get_id(): k for k, v in enumerate(variables)}
    present = [a for a in angles if a.get_id() in index]
    if not present:
        return expression
    graph = ExpressionGraph(variables)
    root = graph.add_expression(expression)
    pairs, leaves, back = [], {}, {}
    for angle in present:
        s = Variable(f"sin_{angle.get_name()}")
        c = Variable(f"cos_{angle.get_name()}")
        pairs.append((s, c))
        back[s], back[c] = sym.sin(angle), sym.cos(angle)
        variable_node = graph.node("var", (), index[angle.get_id()])
        for op, replacement in (("sin", s), ("cos", c)):
            node = graph.find(op, (variable_node,))
            if node is not None:
                leaves[node] = Expression(replacement)
    substituted = graph.to_expression(root, leaves)
    try:
        polynomial = Polynomial(substituted)
    except RuntimeError:
        return expression  # not polynomial in the trigonometric terms: leave it
    return _reduce(polynomial, pairs).ToExpression().Substitute(back)


def _reduce(polynomial: Polynomial, pairs) -> Polynomial:
    """Replace c^p by c^(p mod 2) (1 - s^2)^(p div 2) for each (s, c) pair; drop round-off."""
    result = Polynomial()
    for monomial, coefficient in polynomial.monomial_to_coefficient_map().items():
        term = Polynomial(coefficient)
        powers = {v.get_id(): (v, p) for v, p in monomial.get_powers().items()}
        for s, c in pairs:
            degree = powers.pop(c.get_id(), (c, 0))[1]
            for _ in range(degree // 2):
                term = term * Polynomial(1.0 - Expression(s) * Expression(s))
            if degree % 2:
                term = term * Polynomial(Expression(c))
        for variable, degree in powers.values():
            term = term * Polynomial(Expression(variable) ** degree)
        result = result + term
    return _without_round_off(result)


def _without_round_off(polynomial: Polynomial) -> Polynomial:
    """Drop the monomials whose coefficients are round-off of a cancellation.

    Terms that cancel exactly in the model (a sum of rotations that is 0) come out
    of Drake's floating-point kinematics as coefficients like 2e-16 beside
    coefficients of order 1; those below ``ROUND_OFF`` times the largest are dropped.
    """
    terms = polynomial.monomial_to_coefficient_map()
    magnitude = {m: abs(c.Evaluate()) for m, c in terms.items()}
    largest = max(magnitude.values(), default=0.0)
    kept = Polynomial()
    for monomial, coefficient in terms.items():
        if magnitude[monomial] > ROUND_OFF * largest:
            kept = kept + Polynomial(coefficient * monomial.ToExpression())
    return kept
