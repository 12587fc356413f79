r"""A closed-loop vector field as a Taylor polynomial with a certified remainder bound.

In scaled error coordinates z (x = x_c + D z, D diagonal and positive) and for one
piece of the (saturated) law, u = u_c - K D z on the unsaturated components and a
bound on the saturated ones, the field f̄(z) = f(x_c + D z, u(z)) - x'_c is split as

.. math::

    \bar f_i(z) = p_i(z) + r_i(z), \qquad
    |r_i(z)| \le c_i \Big(\sum_{j \in J_i} z_j^2\Big)^{k/2}
    \quad \text{for } z \in [-a, a]^n,

p_i the Taylor polynomial of degree d = k - 1 at z = 0 and r_i its Lagrange remainder:
r_i(z) = (1/k!) sum_{|alpha| = k} (k!/alpha!) d^alpha f̄_i(xi) z^alpha for a xi on the
segment [0, z], so |r_i| <= B_i/k! (sum_{j in J_i} |z_j|)^k <= B_i |J_i|^{k/2}/k! q_i^{k/2}
with q_i = sum_{j in J_i} z_j^2, where B_i bounds every k-th partial derivative over the
box (interval arithmetic on the symbolic derivatives, outward rounding, on a grid of
sub-boxes) and J_i holds the variables some non-zero k-th partial involves. Polynomial
fields of degree <= d have no remainder (c_i = 0). The default d = 4 makes the remainder
of sin and cos of fifth order (their fourth-degree terms about an equilibrium vanish or
are kept exactly).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from pydrake.symbolic import Expression, Polynomial, TaylorExpand, Variables

from systems.errors import SolverFailedError
from systems.plants.expression_graph import ExpressionGraph
from systems.plants.interval_program import IntervalProgram


def as_expression(value) -> Expression:
    """A float, Variable or Expression as an Expression."""
    return value if isinstance(value, Expression) else Expression(value)


TAYLOR_DEGREE = 4
"""Degree d of the Taylor polynomial p; the remainder is bounded by derivatives of order d + 1."""

BOUND_SPLITS = 4
"""Each coordinate of the box is split in this many pieces for the interval bound."""

MAX_SPLIT_BOXES = 4096
"""At most this many sub-boxes (the splits are reduced in high dimension)."""


@dataclass(frozen=True)
class RemainderBound:
    """|r_i(z)| <= c_i (sum_{j in J_i} z_j^2)^(order/2) on the box [-a, a]^n.

    Attributes
    ----------
    c : ndarray (components,)
        The coefficients c_i (0: no remainder).
    support : tuple of tuple of int
        J_i, the variables of the bound of each component.
    half_width : ndarray (n,)
        a, the box's half widths in z.
    order : int
        k, the order of the remainder.
    """

    c: np.ndarray
    support: tuple
    half_width: np.ndarray
    order: int


ROUNDING_FLOOR = 1e-12
"""Taylor coefficients below this times the largest of their component are rounding
(sin(pi) = 1.2e-16, not 0) and are dropped."""


def _cleaned(p: Polynomial) -> Polynomial:
    terms = {m: float(c.Evaluate()) for m, c in p.monomial_to_coefficient_map().items()}
    largest = max((abs(c) for c in terms.values()), default=0.0)
    kept = Polynomial()
    for monomial, coefficient in terms.items():
        if abs(coefficient) > ROUNDING_FLOOR * largest:
            kept += Polynomial({monomial: coefficient})
    return kept


class TaylorModel:
    """f̄(z) of one piece of the law (see module docstring).

    Parameters
    ----------
    z : ndarray of pydrake.symbolic.Variable (n,)
        The indeterminates.
    field : ndarray of Expression (components,)
        f̄(z), already in z (the state and the piece's input substituted).
    degree : int
        d, the Taylor polynomial's degree.
    """

    def __init__(self, z, field, degree: int = TAYLOR_DEGREE):
        self.degree = int(degree)
        self.order = self.degree + 1
        self.z = np.asarray(z)
        self.n = self.z.size
        field = [as_expression(e) for e in field]
        self.components = len(field)
        self.field = field
        zero = {v: 0.0 for v in self.z}
        self.indeterminates = Variables(self.z)
        self.taylor = [_cleaned(Polynomial(TaylorExpand(e, zero, self.degree),
                                           self.indeterminates)) for e in field]
        self._remainder_program, self._rows, self.support = self._fourth_derivatives(field)

    def _fourth_derivatives(self, field):
        graph = ExpressionGraph(list(self.z))
        nodes, rows, support = [], [], []
        for i, e in enumerate(field):
            root = graph.add_expression(e)
            involved = set()
            for alpha in itertools.combinations_with_replacement(range(self.n), self.order):
                d = root
                for j in alpha:
                    d = graph.derivative(d, j)
                    if d == graph.zero:
                        break
                if d != graph.zero:
                    nodes.append(d)
                    rows.append(i)
                    involved.update(alpha)
            support.append(tuple(sorted(involved)))
        program = IntervalProgram(graph, nodes) if nodes else None
        return program, np.array(rows, dtype=int), tuple(support)

    @property
    def has_remainder(self) -> bool:
        return self._remainder_program is not None

    def remainder_bound(self, half_width) -> RemainderBound:
        """The bound on the box [-a, a]^n (``half_width`` = a, shape (n,)).

        Raises SolverFailedError when a derivative of order k has no finite bound on the box.
        """
        a = np.broadcast_to(np.asarray(half_width, dtype=float), (self.n,)).copy()
        c = np.zeros(self.components)
        if self._remainder_program is None:
            return RemainderBound(c, self.support, a, self.order)
        splits = BOUND_SPLITS
        while splits > 1 and splits ** self.n > MAX_SPLIT_BOXES:
            splits -= 1
        edges = [np.linspace(-a[j], a[j], splits + 1) for j in range(self.n)]
        cells = np.array(list(itertools.product(range(splits), repeat=self.n)))
        lower = np.stack([edges[j][cells[:, j]] for j in range(self.n)], axis=1)
        upper = np.stack([edges[j][cells[:, j] + 1] for j in range(self.n)], axis=1)
        result = self._remainder_program.evaluate(lower, upper)
        magnitude = np.maximum(np.abs(result.lower), np.abs(result.upper)).max(axis=0)
        if not np.all(np.isfinite(magnitude)):
            raise SolverFailedError(
                "certificate: a derivative of order k of the closed-loop field has no finite "
                f"bound on the box of half widths {a}; certify a smaller region",
                status="remainder_unbounded")
        for i in range(self.components):
            mine = magnitude[self._rows == i]
            if mine.size:
                # A relative inflation covers the rounding of the Taylor coefficients.
                c[i] = (mine.max() * len(self.support[i]) ** (0.5 * self.order)
                        / math.factorial(self.order) * (1.0 + 1e-9))
        return RemainderBound(c, self.support, a, self.order)
