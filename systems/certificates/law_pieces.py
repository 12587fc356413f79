"""The saturated law u = sat(u_c - K (x - x_c)) as pieces with polynomial dynamics.

For each input j the law is either unsaturated (``linear``: u_j = u_c,j - (K D z)_j on
{(u_hi,j - u_j)(u_j - u_lo,j) >= 0}), at its upper bound (``upper``: u_j = u_hi,j on
{u_c,j - (K D z)_j - u_hi,j >= 0}) or at its lower bound (``lower``). A piece is one choice
per input (3^m of them; an infinite bound removes its piece); the pieces cover the state
space and the saturated field is continuous across their boundaries, so a property shown
on every piece holds for the saturated closed loop. With ``restrict`` only the
unsaturated piece is kept and the level is capped where the law stops saturating:

.. math::

    \\rho_{sat} = \\min_j \\frac{\\min(u_{hi,j} - u_{c,j}, u_{c,j} - u_{lo,j})^2}
                              {k_j S^{-1} k_j^T}.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from pydrake.symbolic import Polynomial, Variables

from systems.certificates.denominator import cleared, common_denominator
from systems.certificates.taylor_model import TaylorModel, as_expression
from systems.plants.expression_graph import ExpressionGraph
from systems.plants.interval_program import IntervalProgram
from systems.plants.plant import Plant

SATURATION_MODES = ("piecewise", "restrict")
"""``piecewise``: certify every piece of the saturated law; ``restrict``: only where the
law does not saturate (the level capped by rho_sat)."""


@dataclass(frozen=True, eq=False)
class LocalLoop:
    """The closed loop near one point x_c of a reference (or the goal).

    Attributes
    ----------
    x_c, xdot_c : ndarray (n,)
        The centre and its velocity (0 at an equilibrium).
    u_c : ndarray (m,)
        The law's feedforward at the centre (u_ref - k0, or u_f).
    K : ndarray (m, n)
    S, S_dot : ndarray (n, n)
        V = (x - x_c)' S (x - x_c) and its time derivative (0 at the goal).
    """

    x_c: np.ndarray
    xdot_c: np.ndarray
    u_c: np.ndarray
    K: np.ndarray
    S: np.ndarray
    S_dot: np.ndarray

    @property
    def scaling(self) -> np.ndarray:
        """D = diag(sqrt(diag(S^-1))): x - x_c = D z, so {V <= rho} lies in |z_j| <= sqrt(rho)."""
        return np.sqrt(np.diag(np.linalg.inv(self.S)))


@dataclass(eq=False)
class LawPiece:
    """One piece: its Taylor model, its region's polynomials g >= 0 and its input modes.

    ``denominator``: None, or the interval program of the common denominator d(z) by which
    the model's field was multiplied (systems/certificates/denominator.py); a level counts
    only where d > 0 on the model's box (``denominator_lower``).
    """

    modes: tuple
    model: TaylorModel
    region: list
    input_offsets: np.ndarray
    input_gain: np.ndarray
    slack: np.ndarray
    denominator: IntervalProgram | None = None

    def denominator_lower(self, half_width: np.ndarray) -> float:
        """A lower bound of d(z) on the box [-a, a]^n (inf without a denominator)."""
        if self.denominator is None:
            return np.inf
        a = np.asarray(half_width, dtype=float)
        splits = 4
        edges = [np.linspace(-a[j], a[j], splits + 1) for j in range(a.size)]
        cells = np.array(list(itertools.product(range(splits), repeat=a.size)))
        lower = np.stack([edges[j][cells[:, j]] for j in range(a.size)], axis=1)
        upper = np.stack([edges[j][cells[:, j] + 1] for j in range(a.size)], axis=1)
        bound = self.denominator.evaluate(lower, upper).lower
        return float(np.min(bound)) if np.all(np.isfinite(bound)) else -np.inf

    def region_at(self, rho: float, P_inv: np.ndarray) -> list:
        """The region's polynomials that {z' P z <= rho} does not already imply: an
        unsaturated input's slab is implied while sqrt(rho k P^-1 k') <= its slack."""
        kept = []
        for j, g in self.region:
            k = self.input_gain[j]
            reach = np.sqrt(max(rho, 0.0) * k @ P_inv @ k)
            if self.modes[j] == "linear" and reach <= self.slack[j]:
                continue
            kept.append(g)
        return kept

    def reaches(self, rho: float, P_inv: np.ndarray) -> bool:
        """Whether the piece's region can meet {z' P z <= rho} (each saturated input must
        be reachable: max over the ellipse of -(K D z)_j is sqrt(rho k P^-1 k'))."""
        for j, mode in enumerate(self.modes):
            if mode == "linear":
                continue
            k = self.input_gain[j]
            reach = np.sqrt(max(rho, 0.0) * k @ P_inv @ k)
            if mode == "upper" and self.input_offsets[j] + reach < 0:
                return False
            if mode == "lower" and self.input_offsets[j] - reach > 0:
                return False
        return True


def saturation_level(loop: LocalLoop, lower, upper) -> float:
    """rho_sat of the module docstring (inf without finite bounds; 0 if u_c is on a bound)."""
    S_inv = np.linalg.inv(loop.S)
    rho = np.inf
    for j in range(loop.u_c.size):
        margin = min(upper[j] - loop.u_c[j], loop.u_c[j] - lower[j])
        k = loop.K[j]
        if np.isfinite(margin):
            rho = min(rho, max(margin, 0.0) ** 2 / float(k @ S_inv @ k))
    return float(rho)


def law_pieces(plant: Plant, loop: LocalLoop, z, mode: str, lower, upper,
               clear_denominator: bool = False) -> list[LawPiece]:
    """The pieces of the law saturated to [lower, upper] around ``loop`` in the
    indeterminates z (infinite bounds: no saturation). ``clear_denominator``: a rational
    field with one common denominator d is modelled as d f (systems/certificates/
    denominator.py; at an equilibrium only, x'_c = 0)."""
    x_vars, u_vars, f = plant.symbolic_dynamics
    denominator = common_denominator(f) if clear_denominator and not np.any(loop.xdot_c) \
        else None
    if denominator is not None:
        try:
            f = np.array([cleared(e, denominator) for e in f])
        except ValueError:
            denominator = None
    D = loop.scaling
    x = [loop.x_c[i] + D[i] * z[i] for i in range(len(z))]
    gain = loop.K * D[None, :]
    u_linear = [loop.u_c[j] - sum(gain[j, i] * z[i] for i in range(len(z)))
                for j in range(loop.u_c.size)]
    indeterminates = Variables(np.asarray(z))
    slack = np.minimum(upper - loop.u_c, loop.u_c - lower)
    choices = []
    for j in range(loop.u_c.size):
        options = ["linear"]
        if mode == "piecewise":
            options += [name for name, bound in (("upper", upper[j]), ("lower", lower[j]))
                        if np.isfinite(bound)]
        choices.append(options)
    pieces = []
    for modes in itertools.product(*choices):
        u, region, offsets = [], [], np.zeros(len(modes))
        for j, m in enumerate(modes):
            lin = as_expression(u_linear[j])
            if m == "linear":
                u.append(lin)
                if mode == "piecewise" and (np.isfinite(upper[j]) or np.isfinite(lower[j])):
                    region.append((j, Polynomial(_slab(lin, lower[j], upper[j]),
                                                 indeterminates)))
            elif m == "upper":
                u.append(as_expression(upper[j]))
                region.append((j, Polynomial(lin - upper[j], indeterminates)))
                offsets[j] = loop.u_c[j] - upper[j]
            else:
                u.append(as_expression(lower[j]))
                region.append((j, Polynomial(lower[j] - lin, indeterminates)))
                offsets[j] = loop.u_c[j] - lower[j]
        substitution = {v: as_expression(e) for v, e in zip(x_vars, x, strict=True)}
        substitution.update({v: e for v, e in zip(u_vars, u, strict=True)})
        field = [f[i].Substitute(substitution) - loop.xdot_c[i] for i in range(plant.n)]
        program = None
        if denominator is not None:
            graph = ExpressionGraph(list(z))
            program = IntervalProgram(graph, [graph.add_expression(
                denominator.Substitute(substitution))])
        pieces.append(LawPiece(modes=tuple(modes), model=TaylorModel(z, field), region=region,
                               input_offsets=offsets, input_gain=gain, slack=slack,
                               denominator=program))
    return pieces


def _slab(u, lower: float, upper: float):
    if np.isfinite(lower) and np.isfinite(upper):
        return (upper - u) * (u - lower)
    return (upper - u) if np.isfinite(upper) else (u - lower)
