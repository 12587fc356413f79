r"""The sums-of-squares program that certifies one level of V on every piece of the law.

With V(z) = z' P z (P = D S D), the Taylor part V'_p = z' D S' D z + 2 z' D S p(z) and the
remainder of systems/certificates/taylor_model.py (|r_i| <= c_i q_i^{k/2}, q_i = sum_{j in
J_i} z_j^2), V' = V'_p + sum_i a_i r_i with a_i = 2 (S D z)_i. With e = 1 for an odd order k
and e = 2 for an even one, h = (k - e)/2, |a_i| q_i^{k/2} = q_i^h |a_i| q_i^{e/2}, and for any
gamma_i > 0, |a_i| q_i^{e/2} <= (a_i^2 / gamma_i + gamma_i q_i^e) / 2, so the rate is bounded
by a polynomial:

.. math::

    \dot V \le W(z) = \dot V_p(z) + \sum_i \frac{c_i q_i^h}{2} \big(a_i^2 / \gamma_i
                    + \gamma_i q_i^e\big), \qquad
    \gamma_i = |2 (D S)_{:, i}| / \rho^{(e - 1)/2} .

Each piece's region {g_k >= 0} enters by the S-procedure:

``sublevel`` (the goal; d = max(1, (deg W + deg lambda) / 2 - 1)): with lambda free
(a constant by default) and sigma_k SOS,

.. math::

    (z^T z)^d (V - \rho) + \lambda(z) W(z) - \sum_k \sigma_k g_k \ \text{is SOS},

so W = 0 only where V >= rho: W has no zero on the piece's region within {0 < V < rho}, a
convex set minus the origin, so W has one sign there, checked negative at a sample point
(``_negative_somewhere``; near 0 for the unsaturated piece). Then V' <= W < 0 for the true
field on every piece, and the pieces cover the ellipsoid.

``boundary`` (a funnel knot; rho' the slope of rho(t) on the segment):

.. math::

    \dot\rho - W(z) - \lambda(z) (\rho - V) - \sum_k \sigma_k g_k \ \text{is SOS},

so V' <= W < rho' on the boundary V = rho. Each program maximizes t <= 1 with the
constraint's Gram matrix minus t I positive semidefinite; its answer counts only if the
solver reports success and the Gram check of systems/certificates/gram_check.py holds for
every piece.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.solvers import ClarabelSolver, CsdpSolver, MathematicalProgram, ScsSolver
from pydrake.symbolic import MonomialBasis, Polynomial, Variables

from systems.certificates.gram_check import GramCheck, check_gram
from systems.certificates.law_pieces import LawPiece, LocalLoop
from systems.errors import ParameterError

SOLVERS = {"clarabel": ClarabelSolver, "scs": ScsSolver, "csdp": CsdpSolver}
"""The SDP solvers of the wheel (Mosek needs a license)."""

KINDS = ("sublevel", "boundary")

SUBLEVEL_MULTIPLIER_DEGREE = 0
"""Degree of lambda in the ``sublevel`` program (0: a constant multiplier, a smaller SDP)."""

REGION_MULTIPLIER_DEGREE = 2
"""Degree of lambda in the ``sublevel`` program of a piece with region constraints (a
saturated piece, or the unsaturated one past rho_sat)."""

MAX_MARGIN = 1.0
"""The program maximizes t <= this with G - t I PSD: an interior Gram matrix, so the
Gram check has a margin to spare (a feasibility solve may return a boundary point)."""


@dataclass(frozen=True)
class LevelCheck:
    """The verdict of one level.

    Attributes
    ----------
    certified : bool
        The solver succeeded and every piece's Gram check holds.
    status : str
        The solver's result ("kSolutionFound", ...).
    margin : float
        The smallest Gram margin over the pieces (> 0 certifies; -inf when unsolved).
    pieces : int
        Pieces of the law that reach the level set.
    """

    certified: bool
    status: str
    margin: float
    pieces: int


def check_level(pieces: list[LawPiece], loop: LocalLoop, z, rho: float, kind: str,
                rho_dot: float = 0.0, solver: str = "clarabel") -> LevelCheck:
    """Solve the SOS program of the module docstring for the level ``rho``."""
    if kind not in KINDS:
        raise ParameterError(f"kind must be one of {KINDS}, got {kind!r}")
    if solver not in SOLVERS:
        raise ParameterError(f"solver must be one of {sorted(SOLVERS)}, got {solver!r}")
    D = loop.scaling
    P = D[:, None] * loop.S * D[None, :]
    P_dot = D[:, None] * loop.S_dot * D[None, :]
    P_inv = np.linalg.inv(P)
    active = [piece for piece in pieces if piece.reaches(rho, P_inv)]
    box = np.full(len(z), np.sqrt(rho))
    if any(piece.denominator_lower(box) <= 0 for piece in active):
        return LevelCheck(False, "denominator not positive on the box", -np.inf, len(active))
    prog = MathematicalProgram()
    prog.AddIndeterminates(np.asarray(z))
    margin = prog.NewContinuousVariables(1, "t")[0]
    prog.AddBoundingBoxConstraint(0.0, MAX_MARGIN, margin)
    prog.AddLinearCost(-margin)
    constraints, signs = [], []
    for piece in active:
        *constraint, W = _add_piece(prog, piece, z, P, P_dot, D[:, None] * loop.S, rho,
                                    rho_dot, kind, margin, piece.region_at(rho, P_inv))
        constraints.append(constraint)
        if kind == "sublevel":
            signs.append(_negative_somewhere(W, [g for _, g in piece.region], z, P, rho))
    if not all(signs):
        return LevelCheck(False, "rate bound not negative in a piece", -np.inf, len(active))
    result = SOLVERS[solver]().Solve(prog)
    status = result.get_solution_result().name
    if not result.is_success():
        return LevelCheck(False, status, -np.inf, len(active))
    checks = [check_gram(result, *c) for c in constraints]
    margin = min((c.margin for c in checks), default=np.inf)
    return LevelCheck(bool(margin > 0 and all(c.valid for c in checks)), status, float(margin),
                      len(active))


def _add_piece(prog, piece: LawPiece, z, P, P_dot, DS, rho, rho_dot, kind, margin, region):
    """Add one piece's SOS constraint; return what the Gram check needs."""
    n = len(z)
    bound = piece.model.remainder_bound(np.full(n, np.sqrt(rho)))
    indeterminates = Variables(np.asarray(z))
    zp = [Polynomial(v, indeterminates) for v in z]
    field = [Polynomial(p.ToExpression(), indeterminates) for p in piece.model.taylor]
    V = _quadratic(P, zp)
    gradient = [sum(2.0 * DS[i, j] * zp[i] for i in range(n)) for j in range(n)]
    V_dot = sum(gradient[j] * field[j] for j in range(n)) + _quadratic(P_dot, zp)
    for i in range(n):
        if bound.c[i] > 0:
            # |a| c q^(k/2) <= c q^h (a^2 / gamma + gamma q^e) / 2 (module docstring).
            q = sum(zp[j] * zp[j] for j in bound.support[i])
            e = 2 - bound.order % 2
            h = (bound.order - e) // 2
            gamma = _balance(DS[:, i], bound.support[i], e, P, rho)
            V_dot += (0.5 * bound.c[i]) * q ** h * (gradient[i] * gradient[i] * (1.0 / gamma)
                                                    + gamma * q ** e)
    degree = max(V_dot.TotalDegree(), 2)
    degree += degree % 2
    lam_degree = (SUBLEVEL_MULTIPLIER_DEGREE if not region else REGION_MULTIPLIER_DEGREE) \
        if kind == "sublevel" else degree - 2
    lam = prog.NewFreePolynomial(indeterminates, lam_degree)
    if kind == "sublevel":
        norm = sum(v * v for v in zp)
        power = max(1, (degree + lam_degree) // 2 - 1)
        base, partner = norm ** power * (V - rho), V_dot
    else:
        base, partner = rho_dot - V_dot, rho - V
    total = base + lam * partner
    multipliers = []
    top = max(total.TotalDegree(), 2)
    for g in region:
        if kind == "sublevel" and _constant_term(g) > 0:
            g = g * norm  # the origin is inside {g > 0}: keep p(0) = 0 (Parrilo's form)
        sigma_degree = top - g.TotalDegree()
        sigma_degree -= sigma_degree % 2
        sigma, gram = _sos(prog, indeterminates, max(sigma_degree, 0))
        multipliers.append((sigma, gram, g))
        total = total - sigma * g
    basis = _newton_basis(total, indeterminates)
    square_norm = Polynomial()
    for monomial in basis:
        square_norm += Polynomial({monomial * monomial: 1.0})
    gram = prog.AddSosConstraint(total - margin * square_norm, basis)
    return base, lam, partner, multipliers, gram, basis, margin, V_dot


SIGN_SAMPLES = 512
"""Points of the ellipse tried for the sign of W on a piece (see _negative_somewhere)."""


def _negative_somewhere(W: Polynomial, region, z, P: np.ndarray, rho: float) -> bool:
    """Whether W < 0 at a point of the piece's region inside {0 < z' P z < rho}.

    The ``sublevel`` program shows that W has no zero on the piece's region within the
    punctured ellipsoid, a convex set (minus the origin) for every piece: one point with
    W < 0 fixes the sign on all of it (for the unsaturated piece the LQR's linearization
    already does near 0). Points: a fixed sample of the ellipse, scaled towards the origin,
    and the points nearest the origin of each region's boundary plane."""
    n = len(z)
    rng = np.random.default_rng(0)
    directions = rng.standard_normal((SIGN_SAMPLES, n))
    directions /= np.sqrt(np.einsum("ki,ij,kj->k", directions, P, directions))[:, None]
    Z = np.sqrt(rho) * directions * np.linspace(0.02, 0.98, SIGN_SAMPLES)[:, None]
    for g in region:
        a, b = _affine(g, z)
        if a is not None and np.any(a):
            nearest = -b * np.linalg.solve(P, a) / (a @ np.linalg.solve(P, a))
            Z = np.vstack([Z, nearest * (1.0 + 1e-9)])
    inside = np.einsum("ki,ij,kj->k", Z, P, Z) < rho
    for g in region:
        inside &= np.asarray(g.EvaluateIndeterminates(list(z), Z.T)) >= 0
    if not inside.any():
        return False
    return bool(np.any(np.asarray(W.EvaluateIndeterminates(list(z), Z[inside].T)) < 0))


def _affine(g: Polynomial, z):
    """(a, b) with g = a' z + b when g has degree 1, else (None, None)."""
    if g.TotalDegree() != 1:
        return None, None
    a, b = np.zeros(len(z)), 0.0
    index = {v.get_id(): i for i, v in enumerate(z)}
    for monomial, coefficient in g.monomial_to_coefficient_map().items():
        value = float(coefficient.Evaluate())
        powers = monomial.get_powers()
        if not powers:
            b = value
        else:
            (variable,) = powers
            a[index[variable.get_id()]] = value
    return a, b


def _balance(column, support, e: int, P: np.ndarray, rho: float) -> float:
    """gamma = sqrt(mean a^2 / mean q^e) over points of the boundary z' P z = rho (a fixed
    grid of directions): the AM-GM bound is tight where |a| = gamma q^(e/2)."""
    n = P.shape[0]
    directions = np.random.default_rng(0).standard_normal((256, n))
    directions /= np.sqrt(np.einsum("ki,ij,kj->k", directions, P, directions))[:, None]
    Z = np.sqrt(rho) * directions
    a = 2.0 * Z @ column
    q = np.sum(Z[:, list(support)] ** 2, axis=1)
    return float(max(np.sqrt(np.mean(a**2) / max(np.mean(q**e), 1e-300)), 1e-12))


def _newton_basis(p: Polynomial, indeterminates):
    """Drake's monomial basis of ``p`` (its Newton polytope), read from a scratch program."""
    scratch = MathematicalProgram()
    scratch.AddIndeterminates(indeterminates)
    scratch.AddDecisionVariables(list(p.decision_variables()))
    return scratch.AddSosConstraint(p)[1]


def _constant_term(g: Polynomial) -> float:
    for monomial, coefficient in g.monomial_to_coefficient_map().items():
        if monomial.total_degree() == 0:
            return float(coefficient.Evaluate())
    return 0.0


def _sos(prog, indeterminates, degree):
    """A SOS multiplier of ``degree``: (polynomial, Gram variables, monomial basis)."""
    basis = MonomialBasis(indeterminates, degree // 2)
    poly, gram = prog.NewSosPolynomial(basis)
    return poly, (gram, basis)


def _quadratic(M, zp):
    n = len(zp)
    return sum(M[i, j] * zp[i] * zp[j] for i in range(n) for j in range(n) if M[i, j] != 0.0) \
        if np.any(M != 0) else 0.0 * zp[0]


__all__ = ["GramCheck", "LevelCheck", "SOLVERS", "check_level"]
