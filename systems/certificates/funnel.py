"""Stage 2: a funnel along the reference, verified at the knots and sampled between them.

With V(t, x) = (x - x_ref(t))' S(t) (x - x_ref(t)) (the stage-2 S(t)) and rho(t) piecewise
linear on knots t_0 < ... < t_N = t_f, the funnel

.. math::

    F = \\{(t, x) : V(t, x) \\le \\rho(t), \\ t \\in [t_0, t_f]\\}

holds its states if V' < rho' on its boundary V = rho(t) (every trajectory that starts in
it stays in it), for the saturated stage-2 law u = sat(u_ref - K(t)(x - x_ref) - k0). The
``boundary`` SOS program of systems/certificates/level_set_program.py certifies this at
both ends of every segment (time frozen at the knot, rho' = (rho_{k+1} - rho_k) / h); between
the knots the condition is sampled (``between_margin``), not proved, and a sampled violation
withdraws the certificate. rho is maximized backward from the goal: rho_N is the largest
level around x_ref(t_f) inside the certified stage-1 set (S(t_f) = S_stage1),

.. math::

    \\sqrt{\\rho_N} = \\sqrt{\\rho_{goal}} - \\|x_{ref}(t_f) - x_f\\|_{S_1},

so every state in the funnel's entrance {V(t_0, x) <= rho_0} reaches the goal's certified
region at t_f, where the stage-1 law takes over. With ``saturation="restrict"`` every knot's
level is also capped by rho_sat(t_k), the largest level where the law does not saturate (the
SOS programs then certify the unsaturated law alone); ``"piecewise"`` certifies every piece.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
from pydrake.solvers import MathematicalProgram

from systems.certificates.goal_region import METHOD, GoalRegionCertificate, tracker_bounds
from systems.certificates.law_pieces import LocalLoop, law_pieces, saturation_level
from systems.certificates.level_set_program import check_level
from systems.certificates.options import CertificateOptions
from systems.certificates.sampled_check import ellipsoid_points, lyapunov_rate
from systems.errors import ParameterError
from systems.lqr.tracker import TwoStageTracker
from systems.plants.plant import Plant
from systems.progress import ProgressCallback
from systems.validation import instance_of, real

_log = logging.getLogger(__name__)

BETWEEN_KNOTS = "sampled"
"""What ``FunnelCertificate.between_knots`` says: V' < rho' is proved by SOS at the knots
and sampled (``between_margin``), not proved, at times between them."""

SCREEN_SAMPLES = 1024
"""Boundary points sampled at both ends of a segment and at its inside times before an
SDP is tried (a sampled violation rejects the trial level without a solve)."""


@dataclass(frozen=True, eq=False)
class FunnelCertificate:
    """The funnel {(x - x_ref(t))' S(t) (x - x_ref(t)) <= rho(t)} on the knots.

    Attributes
    ----------
    certified : bool
        Every segment passed both SDPs with their Gram checks, and no sampled point
        between the knots violates V' < rho'.
    times, rho : ndarray (N + 1,)
        The knots and rho at them (rho piecewise linear between).
    S : ndarray (N + 1, n, n)
        S(t) at the knots.
    x_ref : ndarray (N + 1, n)
    gram_margin : float
        The smallest Gram margin over all certified knots.
    between_margin : float
        The largest sampled (V' - rho') / rho between the knots (< 0).
    rho_goal : float
        The stage-1 level the funnel ends in.
    method, saturation : str
    programs : int
    solve_s : float
    between_knots : str
        How the funnel holds between the knots (``BETWEEN_KNOTS``: sampled, not proved).
    """

    certified: bool
    times: np.ndarray
    rho: np.ndarray
    S: np.ndarray
    x_ref: np.ndarray
    gram_margin: float
    between_margin: float
    rho_goal: float
    method: str
    saturation: str
    programs: int
    solve_s: float
    between_knots: str = "sampled"

    def inscribed_radii(self) -> np.ndarray:
        """sqrt(rho(t_k) / lambda_max(S(t_k))): the largest Euclidean ball in the funnel."""
        return np.sqrt(self.rho / np.array([np.linalg.eigvalsh(S)[-1] for S in self.S]))

    @property
    def entrance_radius(self) -> float:
        return float(self.inscribed_radii()[0])

    def entrance_contains(self, X) -> np.ndarray:
        """Whether each row of X lies in the entrance {V(t_0, x) <= rho_0}."""
        d = np.atleast_2d(np.asarray(X, dtype=float)) - self.x_ref[0]
        return np.einsum("ki,ij,kj->k", d, self.S[0], d) <= self.rho[0]


def local_loop(tracker: TwoStageTracker, t: float) -> LocalLoop:
    """The stage-2 closed loop frozen at time t (t < t_f: the reference's law)."""
    t = min(t, np.nextafter(tracker.t_f, -np.inf))
    return LocalLoop(
        x_c=tracker.x_ref.value(t).reshape(-1),
        xdot_c=tracker.x_ref.EvalDerivative(t, 1).reshape(-1),
        u_c=(tracker.u_ref.value(t) - tracker.k0.value(t)).reshape(-1),
        K=tracker.K.value(t), S=0.5 * (tracker.S.value(t) + tracker.S.value(t).T),
        S_dot=tracker.S.EvalDerivative(t, 1))


def certify_funnel(plant: Plant, tracker: TwoStageTracker, goal: GoalRegionCertificate,
                   options: CertificateOptions | None = None,
                   progress: ProgressCallback | None = None,
                   start: float | None = None,
                   allow_failed_reference: bool = False) -> FunnelCertificate:
    """The funnel of the module docstring, rho maximized knot by knot backward from t_f.

    ``start``: the funnel's first knot t_0 in [tracker.t0, tracker.t_f) (None: tracker.t0);
    a funnel over the end of the reference alone (a tube's window) costs fewer knots.
    A tracker whose reference is "failed" is refused (FailedReferenceError) unless
    ``allow_failed_reference``; "acceptable" warns (``TwoStageTracker.check_reference``).
    """
    instance_of(tracker, "certify_funnel tracker", TwoStageTracker)
    instance_of(goal, "certify_funnel goal", GoalRegionCertificate)
    options = CertificateOptions() if options is None else options
    instance_of(options, "certify_funnel options", CertificateOptions)
    tracker.check_plant(plant)
    tracker.check_reference("certify_funnel", allow_failed_reference)
    if not goal.certified or not np.allclose(goal.x_f, tracker.x_f):
        raise ParameterError("certify_funnel goal must be a certified stage-1 region of this "
                             "tracker's goal: certify_goal_region(plant, tracker) first")
    clock = time.perf_counter()
    lower, upper = tracker_bounds(tracker)
    first = tracker.t0 if start is None else real(start, "certify_funnel start")
    if not tracker.t0 <= first < tracker.t_f:
        raise ParameterError(f"certify_funnel start must lie in [t0, t_f) = [{tracker.t0:g}, "
                             f"{tracker.t_f:g}), got {first:g}")
    times = np.linspace(first, tracker.t_f, options.knots + 1)
    loops = [local_loop(tracker, t) for t in times]
    # The screen's inside times interleave the final check's (which are j / (b + 1)).
    screens = 2 * options.between_samples + 1
    fractions = (np.arange(screens) + 0.5) / screens
    inside = [[(f, local_loop(tracker, times[k] + f * (times[k + 1] - times[k])))
               for f in fractions] for k in range(options.knots)]
    z = MathematicalProgram().NewIndeterminates(plant.n, "z")
    pieces = [law_pieces(plant, loop, z, options.saturation, lower, upper) for loop in loops]
    gap = loops[-1].x_c - goal.x_f
    rho = np.zeros(times.size)
    rho[-1] = max(np.sqrt(goal.rho) - np.sqrt(gap @ goal.S @ gap), 0.0) ** 2
    if options.saturation == "restrict":
        rho[-1] = min(rho[-1], saturation_level(loops[-1], lower, upper))
    rng = np.random.default_rng(options.seed)
    margins, programs, certified = [], 0, rho[-1] > 0
    for k in range(times.size - 2, -1, -1):
        if not certified:
            break
        h = times[k + 1] - times[k]

        def check(level, k=k, h=h):
            return _segment(plant, loops, pieces, inside[k], z, k, level, rho[k + 1], h,
                            lower, upper, rng, options)

        level, verdict, used = _search_backward(check, rho[k + 1], options)
        programs += used
        certified = verdict is not None
        rho[k] = level
        if certified:
            margins.append(verdict)
        if progress is not None:
            progress("funnel", times.size - 1 - k, times.size - 1)
    between = _between(plant, tracker, times, rho, lower, upper, rng, options) \
        if certified else np.inf
    if certified and between >= 0:
        _log.error("%s: a sampled point between the knots leaves the funnel ((V' - rho')/rho "
                   "= %g); not reported as certified", plant.name, between)
    return FunnelCertificate(
        certified=bool(certified and between < 0), times=times,
        rho=rho if certified else np.zeros_like(rho), S=np.array([lp.S for lp in loops]),
        x_ref=np.array([lp.x_c for lp in loops]),
        gram_margin=float(min(margins)) if margins else -np.inf, between_margin=float(between),
        rho_goal=goal.rho, method=METHOD, saturation=options.saturation, programs=programs,
        solve_s=time.perf_counter() - clock, between_knots=BETWEEN_KNOTS)


def _segment(plant, loops, pieces, inside, z, k, level, next_level, h, lower, upper, rng,
             options):
    """Segment k at rho_k = level: the sampled screen at its ends and inside (``inside``:
    (fraction, frozen loop) pairs), then the SDPs at both ends.
    Returns (certified, smallest Gram margin, SDPs solved)."""
    slope = (next_level - level) / h
    ends = ((k, level), (k + 1, next_level))
    if options.saturation == "restrict" and any(
            rho_j > saturation_level(loops[j], lower, upper) for j, rho_j in ends):
        return False, -np.inf, 0  # the unsaturated piece alone holds only where u is inside
    screened = [(loops[j], rho_j) for j, rho_j in ends]
    screened += [(loop, level + f * (next_level - level)) for f, loop in inside]
    for loop, rho_j in screened:
        boundary = ellipsoid_points(rng, loop.S, rho_j, SCREEN_SAMPLES, True)
        if np.max(lyapunov_rate(plant, loop, lower, upper, boundary, slope)) >= 0:
            return False, -np.inf, 0
    worst, used = np.inf, 0
    for j, rho_j in ends:
        verdict = check_level(pieces[j], loops[j], z, rho_j, "boundary", rho_dot=slope,
                              solver=options.solver)
        used += 1
        if not verdict.certified:
            return False, -np.inf, used
        worst = min(worst, verdict.margin)
    return True, worst, used


def _search_backward(check, next_level: float, options: CertificateOptions):
    """The largest rho_k the segment certifies: up by doubling from rho_{k+1}, down by
    halving, then bisection. Returns (rho_k, smallest Gram margin or None, SDPs)."""
    good, good_margin, bad, programs = 0.0, None, np.inf, 0
    trial = next_level
    for _ in range(4 * options.max_programs):
        ok, margin, used = check(trial)
        programs += used
        if ok:
            good, good_margin = trial, margin
        else:
            bad = trial
        if np.isfinite(bad) and good > 0 and bad / good - 1.0 < options.relative_tolerance:
            break
        if programs >= options.max_programs and good > 0:
            break
        if good == 0.0 and trial < 1e-9 * next_level:
            break
        trial = (2.0 * trial if not np.isfinite(bad) else
                 0.5 * trial if good == 0.0 else np.sqrt(good * bad))
    return good, good_margin, programs


def _between(plant, tracker, times, rho, lower, upper, rng, options) -> float:
    """The largest sampled (V' - rho') / rho on the boundary at times inside each segment."""
    worst = -np.inf
    count = max(options.check_samples // max(options.between_samples, 1), 16)
    for k in range(times.size - 1):
        slope = (rho[k + 1] - rho[k]) / (times[k + 1] - times[k])
        for s in np.linspace(0.0, 1.0, options.between_samples + 2)[1:-1]:
            t = times[k] + s * (times[k + 1] - times[k])
            loop = local_loop(tracker, t)
            level = rho[k] + s * (rho[k + 1] - rho[k])
            boundary = ellipsoid_points(rng, loop.S, level, count, True)
            rate = lyapunov_rate(plant, loop, lower, upper, boundary, slope)
            worst = max(worst, float(np.max(rate)) * 1.0)
    return worst
