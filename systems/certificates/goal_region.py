"""Stage 1: the largest certified sublevel set of the LQR's V at the goal.

For the saturated closed loop x' = f(x, sat(u_f - K (x - x_f))) and V = (x - x_f)' S (x - x_f)
(the stage-1 K and S), the certified level is the largest rho found by a line search
such that the ``sublevel`` SOS program of systems/certificates/level_set_program.py is
feasible and passes its Gram check on every piece of the law: then

.. math::

    \\Omega_\\rho = \\{x : (x - x_f)^T S (x - x_f) \\le \\rho\\}

is forward invariant and every state in it converges to x_f (V' < 0 on Omega_rho minus
x_f), so Omega_rho lies in the region of attraction. The line search starts from the
sampled bound (the smallest sampled level where V' >= 0, which no certificate can
exceed), tries just below it, then halves until a level is certified, then bisects.
Every non-polynomial term is handled by the Taylor polynomial of degree 4 with its
certified remainder (``method``); sin and cos are not substituted (the LQR law is linear in
the angle itself, not in its sine and cosine). A rational field with one common denominator
d (the acrobot's det M(q), Cramer's rule) is multiplied through by d: where d > 0 (checked
by interval arithmetic on every level's box) d V' has the sign of V', and the remainder of
d f is far smaller than that of f (``METHOD_CLEARED``).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
from pydrake.solvers import MathematicalProgram

from systems.certificates.law_pieces import LocalLoop, law_pieces, saturation_level
from systems.certificates.level_set_program import check_level
from systems.certificates.options import CertificateOptions
from systems.certificates.sampled_check import (
    ellipsoid_points,
    lyapunov_rate,
    sampled_level_bound,
)
from systems.certificates.taylor_model import TAYLOR_DEGREE
from systems.lqr.tracker import TwoStageTracker
from systems.plants.plant import Plant
from systems.validation import finite_array, instance_of, real_array
from systems.weights import validated_positive_definite

_log = logging.getLogger(__name__)

METHOD = f"taylor{TAYLOR_DEGREE}+remainder"
"""How non-polynomial dynamics enter every certificate: the Taylor polynomial of degree
TAYLOR_DEGREE and the interval bound of its Lagrange remainder (one order higher)."""

METHOD_CLEARED = f"taylor{TAYLOR_DEGREE}+remainder of d*f, d > 0 the common denominator"
"""The stage-1 method for a rational field with one denominator d (the mass matrix's
determinant of a plant solved by Cramer's rule): d V' is certified, of the same sign as V'
where d > 0 (checked on every level's box), and its remainder is that of d f."""


@dataclass(frozen=True, eq=False)
class GoalRegionCertificate:
    """The certified stage-1 region {(x - x_f)' S (x - x_f) <= rho}.

    Attributes
    ----------
    certified : bool
        A level rho > 0 passed the SDP and its Gram check, and the sampled check.
    rho : float
        The certified level (0 when not certified).
    x_f, S : ndarray
    rho_upper : float
        The sampled bound no level can exceed (inf if none was found; then the search
        was capped at ``rho_cap``).
    rho_saturation : float
        rho_sat, the largest level where the law does not saturate.
    status : str
        The last certified level's solver status, or why nothing was certified.
    gram_margin : float
        The certified level's smallest Gram margin (> 0).
    sampled_margin : float
        The largest sampled V'/V inside and on the certified set (< 0).
    method, saturation : str
    programs : int
        SDPs solved.
    solve_s : float
        Wall time.
    """

    certified: bool
    rho: float
    x_f: np.ndarray
    S: np.ndarray
    rho_upper: float
    rho_saturation: float
    status: str
    gram_margin: float
    sampled_margin: float
    method: str
    saturation: str
    programs: int
    solve_s: float

    @property
    def inscribed_radius(self) -> float:
        """Radius of the largest Euclidean ball about x_f in the set: sqrt(rho / lambda_max(S))."""
        return float(np.sqrt(self.rho / np.linalg.eigvalsh(self.S)[-1]))

    def contains(self, X) -> np.ndarray:
        """Whether each row of X lies in the certified set."""
        d = np.atleast_2d(np.asarray(X, dtype=float)) - self.x_f
        return np.einsum("ki,ij,kj->k", d, self.S, d) <= self.rho


def tracker_bounds(tracker: TwoStageTracker) -> tuple[np.ndarray, np.ndarray]:
    """The bounds the tracker clips to (infinite when it does not saturate)."""
    if tracker.saturate:
        return np.asarray(tracker.input_lower, float), np.asarray(tracker.input_upper, float)
    return np.full(tracker.num_inputs, -np.inf), np.full(tracker.num_inputs, np.inf)


def certify_goal_region(plant: Plant, tracker: TwoStageTracker,
                        options: CertificateOptions | None = None) -> GoalRegionCertificate:
    """The certified stage-1 region of ``tracker`` on ``plant`` (module docstring), for the
    law as the tracker applies it (saturated to its input box when ``tracker.saturate``)."""
    instance_of(tracker, "certify_goal_region tracker", TwoStageTracker)
    tracker.check_plant(plant)
    lower, upper = tracker_bounds(tracker)
    return certify_stage1_region(plant, tracker.x_f, tracker.u_f, tracker.K_stage1,
                                 tracker.S_stage1, lower, upper, options)


def certify_stage1_region(plant: Plant, x_f, u_f, K, S, lower, upper,
                          options: CertificateOptions | None = None) -> GoalRegionCertificate:
    """The certified region of u = sat(u_f - K (x - x_f)) with V = (x - x_f)' S (x - x_f),
    saturated to [lower, upper] (infinite bounds: unsaturated)."""
    instance_of(plant, "certify_stage1_region plant", Plant)
    options = CertificateOptions() if options is None else options
    instance_of(options, "certify_stage1_region options", CertificateOptions)
    n, m = plant.n, plant.m
    x_f = finite_array(x_f, "certify_stage1_region x_f", (n,))
    u_f = finite_array(u_f, "certify_stage1_region u_f", (m,))
    K = finite_array(K, "certify_stage1_region K", (m, n))
    S = validated_positive_definite(S, n, "certify_stage1_region S")
    lower = real_array(lower, "certify_stage1_region lower").reshape(m)
    upper = real_array(upper, "certify_stage1_region upper").reshape(m)
    start = time.perf_counter()
    loop = LocalLoop(x_c=x_f, xdot_c=np.zeros(n), u_c=u_f, K=K, S=S, S_dot=np.zeros((n, n)))
    rng = np.random.default_rng(options.seed)
    rho_sat = saturation_level(loop, lower, upper)
    reference = rho_sat if np.isfinite(rho_sat) and rho_sat > 0 else 1.0
    rho_upper = sampled_level_bound(plant, loop, lower, upper, rng, reference)
    cap = min(rho_upper, 1e6 * reference)
    if options.saturation == "restrict":
        cap = min(cap, rho_sat)
    z = MathematicalProgram().NewIndeterminates(n, "z")
    pieces = law_pieces(plant, loop, z, options.saturation, lower, upper,
                        clear_denominator=True)
    method = METHOD_CLEARED if pieces[0].denominator is not None else METHOD
    rho, check, programs = search_level(
        lambda rho: check_level(pieces, loop, z, rho, "sublevel", solver=options.solver), cap,
        options, exact_cap=cap < rho_upper)
    sampled = -np.inf
    if check is not None:
        inside = np.concatenate([ellipsoid_points(rng, S, rho, options.check_samples, b)
                                 for b in (False, True)])
        sampled = float(np.max(lyapunov_rate(plant, loop, lower, upper, inside)))
    certified = check is not None and sampled < 0
    if check is not None and not certified:
        _log.error("%s: the sampled check contradicts the certificate at rho = %g (V'/V up to "
                   "%g); not reported as certified", plant.name, rho, sampled)
    return GoalRegionCertificate(
        certified=certified, rho=float(rho) if certified else 0.0, x_f=x_f.copy(), S=S.copy(),
        rho_upper=rho_upper, rho_saturation=rho_sat,
        status=check.status if check is not None else "no level certified",
        gram_margin=check.margin if check is not None else -np.inf, sampled_margin=sampled,
        method=method, saturation=options.saturation, programs=programs,
        solve_s=time.perf_counter() - start)


def search_level(check, cap: float, options: CertificateOptions, exact_cap: bool = False):
    """The largest certified level below ``cap``: (rho, its LevelCheck or None, programs).

    Tries ``cap`` itself when ``exact_cap`` (a cap that is not a sampled failure: rho_sat
    or the search's own limit), else just below it; then halves to the first certified
    level and bisects between it and the smallest failed one.
    """
    programs = 0
    trial = cap if exact_cap else cap * (1.0 - 0.5 * options.relative_tolerance)
    good, good_check, bad = 0.0, None, cap
    while programs < options.max_programs and trial > 1e-12 * cap:
        verdict = check(trial)
        programs += 1
        if verdict.certified:
            good, good_check = trial, verdict
            if bad / good - 1.0 < options.relative_tolerance or trial >= cap:
                break
            trial = np.sqrt(good * bad)
        else:
            bad = trial
            trial = 0.5 * trial if good_check is None else np.sqrt(good * bad)
    return good, good_check, programs
