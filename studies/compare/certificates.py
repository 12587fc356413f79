r"""Which controller, when: certificates beside certificates, in one norm.

Per case, each controller's certified set around the tube's first node x_0 = x_ref(t_start)
(run time s = 0), measured in the tube-scaled infinity norm

.. math::

    |d|_\delta = \max_i |d_i| / \delta_i ,

delta the tube's half-widths (radius 1 is the tube's first node box x_0 +- delta). A set's
radius is the largest r with the box x_c +- r delta inside it:

- the LQR's stage-1 region {(x - x_f)' S (x - x_f) <= rho} (sums of squares,
  ``systems.certificates``; about x_f) and its funnel along the reference over the tube's
  window (about x_0): r = sqrt(rho / max_v (delta v)' S (delta v)) over the sign vectors v
  (a convex quadratic is largest on the box at a vertex). Both are certified for w = 0;
- the LQR's sampled region of attraction (the design table's, under vertex w): a ball of
  2-norm radius r_2 in which every sampled run succeeded holds the box of radius
  r_2 / |delta|_2. A sampled estimate, not a certificate;
- ABCD's winning set (certified under |w| <= W: every point of a winning cell wins): the
  largest r with x_0 +- r delta inside the winning cells, i.e. the smallest over losing cells
  of max_i gap_i / delta_i (gap: the distance from x_0 to the cell per coordinate).

Where a set is absent the table says why (no equilibrium at the goal; a design whose SOS
line search costs more than this study's budget, measured by the certificates benchmark).
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from studies.compare.figures import PLANES  # noqa: E402
from studies.harness.results import Table  # noqa: E402
from systems.abcd import Controller  # noqa: E402
from systems.certificates import (  # noqa: E402
    CertificateOptions,
    certify_funnel,
    certify_goal_region,
)
from systems.lqr import TwoStageTracker  # noqa: E402

NORM = "|d|_delta = max_i |d_i| / delta_i (delta: the tube's half-widths; 1 = the first node box)"

FUNNEL_CASES = ("pendulum_w", "pendulum_w_connected")
"""Cases whose LQR funnels over the tube's window are certified (2 states)."""

GOAL_ONLY = {"cart_pole_w": {"lqr_bryson": ""}}
"""Cases whose 4-state stage-1 regions alone are certified here (full run only), by
controller."""

QUICK_ABSENT = "quick mode leaves the 4-state SOS program to the full run"
"""Why a GOAL_ONLY region is absent in ``--quick``."""

TOO_COSTLY = {"cart_pole_w": {
    "lqr_beyond": "its 4-state SOS line search (about ten SDPs past rho_sat) exceeds this "
                  "study's time budget; python -m studies.bench.certificates measures it",
    "lqr_bryson": "a 4-state funnel (two SDPs per knot and trial level) exceeds this study's "
                  "budget"}}
"""Why an LQR set of a case is not certified here."""

EQUILIBRIUM_TOLERANCE = 1e-6
"""|f(x_f, u_f)|_inf above this: the goal is no equilibrium and no stage-1 region exists."""

COLUMNS = ["case", "controller", "set", "kind", "holds under", "centre", "radius |.|_delta",
           "level rho", "time s", "detail"]


@dataclass(frozen=True)
class CertifiedSets:
    """One LQR design's certificates (None: not attempted) and its table rows."""

    goal: object
    funnel: object
    rows: list


def certificate_options(quick: bool) -> CertificateOptions:
    """Four knots over the tube's window (six in the full run), coarser checks when quick."""
    if quick:
        return CertificateOptions(knots=4, check_samples=500, relative_tolerance=0.1)
    return CertificateOptions(knots=6, check_samples=2000)


def ellipse_radius(S: np.ndarray, rho: float, delta: np.ndarray) -> float:
    """Largest r with {|d|_delta <= r} inside {d' S d <= rho} (module docstring)."""
    if not rho > 0:
        return 0.0
    signs = np.array([(1.0,) + v for v in itertools.product((1.0, -1.0), repeat=delta.size - 1)])
    corners = signs * delta[None, :]
    return float(np.sqrt(rho / np.max(np.einsum("ki,ij,kj->k", corners, S, corners))))


def winning_box_radius(controller: Controller, center: np.ndarray, delta: np.ndarray) -> float:
    """Largest r with center +- r delta inside the winning cells (0 if the centre loses)."""
    grid = controller.grid
    if controller.winning_index(center[None, :])[0] < 0:
        return 0.0
    box = grid.covered_box
    radius = float(np.min(np.minimum(center - box.lower, box.upper - center) / delta))
    winning = np.zeros(grid.num_cells, dtype=bool)
    winning[controller.cells] = True
    losing = np.flatnonzero(~winning)
    for first in range(0, losing.size, 1 << 18):
        centres = grid.centers(losing[first:first + (1 << 18)])
        gap = np.maximum(np.abs(centres - center) - 0.5 * grid.eta, 0.0) / delta
        radius = min(radius, float(np.min(np.max(gap, axis=1))))
    return radius


def lqr_sets(case, name: str, tracker: TwoStageTracker, sampled: tuple, quick: bool):
    """The LQR design's stage-1 region, funnel and sampled estimate as table rows.

    ``sampled``: (2-norm radius, seconds) of the design table's region-of-attraction estimate.
    """
    plant, delta, x0 = case.plant, case.tube.delta, case.tube.node_states[0]
    rows, goal, funnel = [], None, None
    residual = float(np.max(np.abs(plant.f(tracker.x_f, tracker.u_f))))
    absent = TOO_COSTLY.get(case.name, {}).get(name)
    if residual > EQUILIBRIUM_TOLERANCE:
        why = (f"absent: the goal is no equilibrium (|f(x_f, u_f)|_inf = {residual:.3g}), so no "
               "stage-1 region exists (and no funnel ends in one)")
        rows += [_absent(case, name, "stage-1 region", why), _absent(case, name, "funnel", why)]
    elif quick and name in GOAL_ONLY.get(case.name, {}):
        rows += [_absent(case, name, "stage-1 region", f"absent: {QUICK_ABSENT}"),
                 _absent(case, name, "funnel", f"absent: {absent}")]
    elif name in GOAL_ONLY.get(case.name, {}) or case.name in FUNNEL_CASES:
        goal = certify_goal_region(plant, tracker, certificate_options(quick))
        rows.append([case.name, name, "stage-1 region (SOS)", "certified" if goal.certified
                     else "not certified", "w = 0", "x_f", ellipse_radius(goal.S, goal.rho, delta),
                     goal.rho, goal.solve_s, f"{goal.method}, saturation {goal.saturation}, "
                     f"Gram margin {goal.gram_margin:.3g}, {goal.programs} SDPs"])
        if case.name in FUNNEL_CASES and goal.certified:
            funnel = certify_funnel(plant, tracker, goal, certificate_options(quick), start=0.0)
            rows.append([case.name, name, "funnel at s = 0 (SOS)", "certified" if funnel.certified
                         else "not certified", "w = 0", "x_0",
                         ellipse_radius(funnel.S[0], funnel.rho[0], delta) if funnel.certified
                         else 0.0, funnel.rho[0], funnel.solve_s,
                         f"{funnel.times.size} knots over the window (SOS at the knots, "
                         f"{funnel.between_knots} between them), {funnel.programs} SDPs"])
        elif case.name in FUNNEL_CASES:
            rows.append(_absent(case, name, "funnel", "absent: the stage-1 region it must end "
                                "in is not certified"))
        else:
            rows.append(_absent(case, name, "funnel", f"absent: {absent}"))
    else:
        rows += [_absent(case, name, "stage-1 region", f"absent: {absent}"),
                 _absent(case, name, "funnel", f"absent: {absent}")]
    radius_2, seconds = sampled
    rows.append([case.name, name, "region of attraction at s = 0", "sampled estimate",
                 "vertex w", "x_0", radius_2 / float(np.linalg.norm(delta)), float("nan"), seconds,
                 f"every sampled run in the 2-norm ball of radius {radius_2:.3g} succeeds"])
    if funnel is not None and funnel.certified and not np.allclose(funnel.x_ref[0], x0):
        rows[-2][-1] += f"; centre x_ref(0) = {np.round(funnel.x_ref[0], 4).tolist()}"
    return CertifiedSets(goal, funnel, rows)


def abcd_row(case, name: str, controller: Controller, record: dict) -> list:
    """ABCD's winning set about x_0 in the norm."""
    x0 = case.tube.node_states[0]
    radius = winning_box_radius(controller, x0, case.tube.delta)
    return [case.name, name, "winning set", "certified", "|w| <= W", "x_0", radius, float("nan"),
            record["design_s"], f"{record['winning']} of {record['cells']} tube cells win; "
            f"verify_controller: {record['verification']['summary']}"]


def _absent(case, name: str, kind: str, why: str) -> list:
    return [case.name, name, kind, "absent", "", "", float("nan"), float("nan"), float("nan"), why]


def mpc_row(case, name: str) -> list:
    return _absent(case, name, "certified set", "absent: the MPC claims no certificate (its "
                   "guarantee is the runs')")


def certificates_table(case_name: str, rows: list) -> Table:
    return Table(f"Certified sets of each controller, {case_name} (beyond the paper)", COLUMNS,
                 rows, note=f"Radii in one norm, {NORM}: the largest box x_c +- r delta inside "
                 "each set (centre x_0 = x_ref(t_start), the tube's first node, or the goal x_f "
                 "for the stage-1 region). The LQR's sums-of-squares region and funnel hold for "
                 "w = 0 (saturated law; systems.certificates), ABCD's winning set under |w| <= W; "
                 "the sampled estimate is the design table's (vertex w), not a certificate. "
                 "time: the certificate's solve (SOS), the design (ABCD), the sampled search "
                 "(region of attraction). Absent sets say why.")


def timed(function):
    """(value, seconds) of ``function()``."""
    start = time.perf_counter()
    value = function()
    return value, time.perf_counter() - start


def certificates_figure(case, found: dict, controllers: dict, sampled: dict, directory):
    """Per plane, the whole sets and a zoom on the tube: ABCD's winning cells, each LQR's
    certified funnel and stage-1 region and its sampled ball, on the same axes."""
    planes = PLANES[case.plant.name]
    fig, axes = plt.subplots(len(planes), 2, figsize=(10.0, 4.4 * len(planes)), squeeze=False)
    for row, plane in zip(axes, planes, strict=True):
        for axis, zoom in zip(row, (False, True), strict=True):
            _sets_panel(axis, case, plane, found, controllers, sampled, zoom)
    fig.suptitle(f"{case.name}: certified sets (SOS for w = 0, abcd for |w| <= W) and the "
                 "sampled estimates", fontsize=10)
    fig.tight_layout()
    path = directory / f"figure_certificates_{case.name}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path, (f"{case.name}: abcd's winning cells (grey), each LQR's certified funnel "
                  "ellipses over the window and stage-1 region (solid) and its sampled region of "
                  "attraction (dashed ball) about x_0 (black dot); projections on each plane, "
                  "left the whole sets, right the tube's window.")


def _sets_panel(axis, case, plane, found, controllers, sampled, zoom: bool) -> None:
    i, j, x_label, y_label = plane
    colors = dict(zip(found, ["tab:purple", "tab:orange", "tab:green", "tab:red"], strict=False))
    x0, nodes, delta = case.tube.node_states[0], case.tube.node_states, case.tube.delta
    controller = controllers.get("abcd")
    if isinstance(controller, Controller):
        cells = np.unique(controller.grid.centers(controller.cells)[:, [i, j]], axis=0)
        axis.scatter(cells[:, 0], cells[:, 1], s=0.5, c="0.7", rasterized=True,
                     label="abcd winning cells (projection)")
    for name, sets in found.items():
        color = colors.get(name, "tab:red")
        if sets.funnel is not None and sets.funnel.certified:
            for k in range(sets.funnel.times.size):
                _ellipse(axis, sets.funnel.x_ref[k], sets.funnel.S[k], sets.funnel.rho[k],
                         (i, j), color, 0.8, f"{name} SOS funnel" if k == 0 else None)
        if sets.goal is not None and sets.goal.certified:
            _ellipse(axis, sets.goal.x_f, sets.goal.S, sets.goal.rho, (i, j), color, 2.0,
                     f"{name} SOS stage-1 region")
        axis.add_patch(plt.Circle(x0[[i, j]], sampled[name][0], fill=False, color=color,
                                  ls="--", lw=0.9, label=f"{name} sampled ball"))
    axis.plot(nodes[:, i], nodes[:, j], "b-", lw=1.0, label="reference")
    axis.plot(x0[i], x0[j], "ko", ms=3)
    if zoom:
        low, high = nodes.min(axis=0) - 3.0 * delta, nodes.max(axis=0) + 3.0 * delta
        axis.set_xlim(low[i], high[i])
        axis.set_ylim(low[j], high[j])
        axis.set_title("the tube's window (+- 3 delta)", fontsize=9)
    else:
        axis.set_title("the whole sets", fontsize=9)
        axis.legend(fontsize=6, loc="best")
    axis.set_xlabel(x_label)
    axis.set_ylabel(y_label)


def _ellipse(axis, centre, S, rho, plane, color, width, label) -> None:
    """The projection on ``plane`` of {(x - c)' S (x - c) <= rho}: y' M^-1 y <= rho with M
    the plane's block of S^-1."""
    M = np.linalg.inv(S)[np.ix_(plane, plane)]
    angle = np.linspace(0.0, 2.0 * np.pi, 120)
    points = np.sqrt(rho) * np.linalg.cholesky(M) @ np.stack([np.cos(angle), np.sin(angle)])
    axis.plot(centre[plane[0]] + points[0], centre[plane[1]] + points[1], color=color, lw=width,
              label=label)
