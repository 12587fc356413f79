"""The numerical check of a solved SOS constraint: is the polynomial really a sum of squares?

An interior-point solver returns a Gram matrix G with p ≈ m' G m only to its tolerance,
and multipliers sigma = m_s' G_s m_s whose G_s may be slightly indefinite. The check
replaces each G_s by its projection on the PSD cone (so each sigma is SOS exactly),
recomputes the certified polynomial p with those multipliers, and writes the residual
e = p - m' G m coefficient by coefficient. If every monomial of e is a product m_i m_j,
e = m' E m with |E|_2 <= |E|_F <= |e|_2 (each coefficient put on one entry pair), so

.. math::

    \\text{margin} = \\lambda_{min}(G) - \\|e\\|_2 > 0 \\;\\Rightarrow\\; p = m^T (G + E) m,
    \\; G + E \\succeq 0,

and p is SOS: the certificate holds up to the rounding of this very check.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.symbolic import Polynomial

MARGIN_FLOOR = 1e-10
"""A margin must exceed this times max(1, |G|_max) (the rounding of the check itself)."""


@dataclass(frozen=True)
class GramCheck:
    """margin = lambda_min(G) - |e|_2 (see module docstring); valid when e fits the basis."""

    margin: float
    min_eigenvalue: float
    residual: float
    valid: bool


def gram_polynomial(G: np.ndarray, basis) -> Polynomial:
    """m' G m as a Polynomial (a coefficient per monomial product)."""
    terms: dict = {}
    for i in range(len(basis)):
        for j in range(len(basis)):
            if G[i, j] != 0.0:
                key = basis[i] * basis[j]
                terms[key] = terms.get(key, 0.0) + float(G[i, j])
    result = Polynomial()
    for monomial, coefficient in terms.items():
        result += Polynomial({monomial: coefficient})
    return result


def check_gram(result, base, lam, partner, multipliers, gram, basis, shift=None) -> GramCheck:
    """The check of the module docstring for one constraint of level_set_program
    (``shift``: the variable t of a constraint written p - t m'm)."""
    total = base + result.GetSolution(lam) * partner
    for _, (sigma_gram, sigma_basis), g in multipliers:
        G_s = np.atleast_2d(result.GetSolution(sigma_gram))
        values, vectors = np.linalg.eigh(0.5 * (G_s + G_s.T))
        projected = (vectors * np.maximum(values, 0.0)) @ vectors.T
        total = total - gram_polynomial(projected, sigma_basis) * g
    G = np.atleast_2d(result.GetSolution(gram))
    G = 0.5 * (G + G.T)
    if shift is not None:  # the constraint was p - t m'm = m' G m: p's Gram is G + t I
        G = G + float(result.GetSolution(shift)) * np.eye(G.shape[0])
    residual = total - gram_polynomial(G, basis)
    products = {basis[i] * basis[j] for i in range(len(basis)) for j in range(len(basis))}
    coefficients, fits = [], True
    for monomial, coefficient in residual.monomial_to_coefficient_map().items():
        value = float(coefficient.Evaluate())
        coefficients.append(value)
        if value != 0.0 and monomial not in products:
            fits = False
    norm = float(np.linalg.norm(coefficients)) if coefficients else 0.0
    lowest = float(np.linalg.eigvalsh(G)[0]) if G.size else 0.0
    margin = lowest - norm
    floor = MARGIN_FLOOR * max(1.0, float(np.max(np.abs(G)))) if G.size else 0.0
    return GramCheck(margin=margin, min_eigenvalue=lowest, residual=norm,
                     valid=bool(fits and margin > floor))
