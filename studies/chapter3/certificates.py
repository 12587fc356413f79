"""Chapter 3, beyond the paper: certified regions of attraction beside the sampled ones.

For each problem and input kind (unsaturated, |u| <= 5) the stage-1 region at the goal and
the funnel along the reference are certified by sums of squares (systems.certificates) and
set on the same axes as the sampled estimate (diagrams.region_of_attraction): radii are the
largest Euclidean balls inside each set, sqrt(rho(t) / lambda_max(S(t))) for the certified
ones, so that both are in one norm. A certified radius above a sampled one would mean one
of the two is wrong; that is checked.
"""

from __future__ import annotations

from dataclasses import dataclass

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from studies.harness.results import Table  # noqa: E402
from systems.certificates import (  # noqa: E402
    CertificateOptions,
    certify_funnel,
    certify_goal_region,
)

FUNNEL_PROBLEMS = ("pendulum_swing_up",)
"""Problems whose funnel is certified here (``--quick``: the saturated kind only)."""

GOAL_PROBLEMS = ("nonlinear3d_transfer",)
"""Problems whose stage-1 region alone is certified in the full run: the 3-state funnel
costs more than this study's budget and is measured by ``python -m studies.bench.certificates``."""

INSIDE = 1e-9
"""Relative slack of "certified radius <= sampled radius"."""

COLUMNS = ["problem", "input", "method", "rho goal", "goal radius", "funnel radius at t0",
           "sampled r(t0)", "SDPs", "goal [s]", "funnel [s]"]


@dataclass(frozen=True)
class Certified:
    """One input kind's certificates (``funnel`` None when the goal was not certified)."""

    goal: object
    funnel: object


def new_table() -> Table:
    return Table("Certified regions of attraction (sums of squares) beside the sampled ones",
                 COLUMNS, [], note="radii: the largest Euclidean ball in each set; goal: the "
                 "stage-1 sublevel set; funnel: rho(t) piecewise linear on the knots, verified by "
                 "SOS at both ends of every segment and sampled between them; method: how "
                 "non-polynomial dynamics are bounded (Taylor polynomial with a certified "
                 "remainder); a radius 0 is not certified; no funnel time: not attempted here. "
                 "ABCD's winning set is absent here: this study computes no abstraction (chapter "
                 "4 does, on its own tube); the comparison study sets both on the same axes.")


def options(quick: bool) -> CertificateOptions:
    """Twelve knots; ``--quick``: a coarser line search and fewer sampled points."""
    if quick:
        return CertificateOptions(knots=12, check_samples=500, relative_tolerance=0.1)
    return CertificateOptions(knots=12, check_samples=2000)


def certify_problem(problem, tracker, estimates, quick: bool, table: Table, result, out):
    """Certify both input kinds, add the table rows, checks and figure."""
    with_funnel = problem.name in FUNNEL_PROBLEMS
    if not with_funnel and (quick or problem.name not in GOAL_PROBLEMS):
        return
    plant = problem.plant
    certified = {}
    for saturate in ((True,) if quick else (False, True)):
        design = tracker.with_saturation(saturate)
        goal = certify_goal_region(plant, design, options(quick))
        funnel = (certify_funnel(plant, design, goal, options(quick))
                  if goal.certified and with_funnel else None)
        certified[saturate] = Certified(goal, funnel)
        sampled = estimates[saturate]
        entrance = funnel.entrance_radius if funnel is not None and funnel.certified else 0.0
        table.rows.append([
            problem.name, "|u| <= 5" if saturate else "unsaturated", goal.method, goal.rho,
            goal.inscribed_radius, entrance, float(sampled.radii[0]),
            goal.programs + (funnel.programs if funnel is not None else 0), goal.solve_s,
            funnel.solve_s if funnel is not None else float("nan")])
        radii = certified_radii(design, funnel, sampled.start_times)
        exceed = radii > sampled.radii * (1.0 + INSIDE)
        result.check(f"{problem.name} ({'|u| <= 5' if saturate else 'unsaturated'}): every "
                     "certified funnel radius lies inside the sampled estimate",
                     not exceed.any(), f"certified {np.round(radii, 4)} vs sampled "
                     f"{np.round(sampled.radii, 4)}")
    if with_funnel:
        result.check(f"{problem.name}: stage-1 region and funnel certified for every input kind",
                     all(c.funnel is not None and c.funnel.certified for c in certified.values()))
    else:
        result.check(f"{problem.name}: stage-1 region certified for every input kind",
                     all(c.goal.certified for c in certified.values()))
    result.figures.append(figure(problem, tracker, certified, estimates, out))


def certified_radii(tracker, funnel, times) -> np.ndarray:
    """sqrt(rho(t) / lambda_max(S(t))) at ``times`` (0 where nothing is certified)."""
    times = np.asarray(times, dtype=float)
    if funnel is None or not funnel.certified:
        return np.zeros(times.size)
    rho = np.interp(times, funnel.times, funnel.rho)
    largest = np.array([np.linalg.eigvalsh(tracker.S.value(t))[-1] for t in times])
    return np.sqrt(rho / largest)


def figure(problem, tracker, certified, estimates, out):
    """Radii over t (sampled steps, certified funnel curves, the goal's radius) and the
    (x1, x2) plane: the funnel's ellipses, the goal's ellipse, the sampled balls."""
    fig, (radius_axis, plane) = plt.subplots(1, 2, figsize=(11.0, 4.0))
    styles = {False: ("unsaturated", "tab:orange"), True: ("|u| <= 5", "tab:purple")}
    times = np.linspace(tracker.t0, tracker.t_f, 200)
    for saturate, found in certified.items():
        (name, color), sampled = styles[saturate], estimates[saturate]
        radius_axis.step(sampled.start_times, sampled.radii, where="post", color=color,
                         ls="--", label=f"sampled, {name}")
        radius_axis.plot(times, certified_radii(tracker, found.funnel, times), color=color,
                         label=f"certified funnel, {name}")
        radius_axis.scatter([tracker.t_f], [found.goal.inscribed_radius], color=color,
                            marker="*", s=80, label=f"certified goal region, {name}")
        if found.funnel is not None and found.funnel.certified:
            for k in range(0, found.funnel.times.size, max(1, found.funnel.times.size // 6)):
                _ellipse(plane, found.funnel.x_ref[k], found.funnel.S[k], found.funnel.rho[k],
                         color, 0.8)
        if found.goal.certified:
            _ellipse(plane, found.goal.x_f, found.goal.S, found.goal.rho, color, 2.0)
        for t, r in zip(sampled.start_times, sampled.radii, strict=True):
            centre = tracker.x_ref.value(t).reshape(-1)[:2]
            plane.add_patch(plt.Circle(centre, r, fill=False, color=color, ls="--", lw=0.8))
    path = tracker.x_ref.vector_values(times)
    plane.plot(path[0], path[1], color="tab:blue", lw=1.5, label="reference")
    plane.set_xlabel("x1")
    plane.set_ylabel("x2")
    plane.set_aspect("equal", adjustable="datalim")
    plane.set_title("(x1, x2): certified ellipses (solid), sampled balls (dashed)")
    radius_axis.set_xlabel("t [s]")
    radius_axis.set_ylabel("largest Euclidean ball radius")
    radius_axis.set_title(f"{problem.label}: certified and sampled regions")
    radius_axis.legend(fontsize=7)
    file = out / f"{problem.name}_certificates.png"
    fig.tight_layout()
    fig.savefig(file, dpi=120)
    plt.close(fig)
    return file, (f"{problem.label}: the certified funnel (SOS) and stage-1 region beside the "
                  "sampled region-of-attraction estimate, radii in one norm, without and with "
                  "saturation; right: the sets' projections on (x1, x2).")


def _ellipse(axis, centre, S, rho, color, width) -> None:
    """The projection on (x1, x2) of {(x - c)' S (x - c) <= rho}: {y : y' M^-1 y <= rho},
    M the leading 2 x 2 block of S^-1."""
    M = np.linalg.inv(S)[:2, :2]
    angle = np.linspace(0.0, 2.0 * np.pi, 120)
    L = np.linalg.cholesky(M)
    points = np.sqrt(rho) * L @ np.stack([np.cos(angle), np.sin(angle)])
    axis.plot(centre[0] + points[0], centre[1] + points[1], color=color, lw=width)
