r"""The cart-pole of Drake's ``cart_pole.sdf`` through trajopt, the tracker, Monte-Carlo and a ROA.

The plant is ``Plant.from_multibody`` of
``package://drake/examples/multibody/cart_pole/cart_pole.sdf`` (m_cart = 10 kg,
m_pole = 1 kg at l = 0.5 m, theta = 0 hanging down), checked against the
textbook equations with those parameters,

.. math::

    \ddot p = \frac{F + m_p s (l \dot\theta^2 + g c)}{m_c + m_p s^2},\qquad
    \ddot\theta = \frac{-F c - m_p l \dot\theta^2 c s - (m_c + m_p) g s}
                        {l (m_c + m_p s^2)},

s = sin theta, c = cos theta. The SDF gives the cart's actuator no effort
limit, so |F| <= ``FORCE_LIMIT`` is imposed here (the plant's input box, where
the tracker saturates), and the references use at most
``REFERENCE_FORCE_LIMIT``, leaving the rest to the feedback. The track is
|p| <= ``TRACK_HALF_LENGTH``: a state bound of the references and a path
constraint the Monte-Carlo judge checks on every logged step.

Swing-up (0, 0, 0, 0) -> (0, pi, 0, 0), min integral F^2 with u(t_f) = 0:
multiple shooting with t_f = ``FINAL_TIME`` fixed from seeded multi-starts,
collocation warm-started from it, and both again with t_f free (cost
+ ``TIME_WEIGHT`` t_f) warm-started from their fixed-t_f solution. The
tracker is designed on the fixed-t_f multiple-shooting reference (the one
that replays best), saturated at |F| <= ``FORCE_LIMIT``, and run from a box
of per-state half-widths ``MC_HALF_WIDTHS`` around x_ref(0), saturated and
(on the same samples) unsaturated.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from diagrams.animation import animate_runs, cart_pole_scene
from diagrams.closed_loop import TrackingClosedLoopFactory
from diagrams.initial_states import samples_around_reference
from diagrams.monte_carlo import run_monte_carlo
from diagrams.region_of_attraction import RegionOfAttractionOptions, estimate_radii
from diagrams.tracking_judge import TrackingJudge
from studies.beyond import figures
from studies.beyond.common import (
    SUCCESS_TOLERANCE,
    SolvedReference,
    check_reference,
    converged,
    half_widths,
    monte_carlo_options,
    monte_carlo_row,
    reference_row,
    settle_time,
    solve_reference,
)
from studies.harness.animations import record_safely
from studies.harness.results import Table
from systems.lqr import TwoStageTracker, TwoStageTrackerOptions, design_two_stage_tracker
from systems.plants import Plant
from systems.plants.cart_pole import SDF_PARAMETERS, cart_pole_sdf, cart_pole_vector_field
from systems.trajopt import CollocationOptions, MultipleShootingOptions
from systems.trajopt.catalog import CART_POLE_SDF_FORCE_LIMIT as FORCE_LIMIT
from systems.trajopt.catalog import CART_POLE_SDF_REFERENCE_FORCE_LIMIT as REFERENCE_FORCE_LIMIT
from systems.trajopt.catalog import (
    CART_POLE_SDF_REFERENCE_OPTIONS,
    CART_POLE_SDF_TRACKER_WEIGHTS,
    cart_pole_sdf_swing_up,
    cart_pole_track_constraint,
)
from systems.trajopt.catalog import CART_POLE_SDF_TIME_WEIGHT as TIME_WEIGHT
from systems.trajopt.catalog import CART_POLE_SDF_TRACK_HALF_LENGTH as TRACK_HALF_LENGTH

STATE_NAMES = ("p [m]", "theta [rad]", "p_dot [m/s]", "theta_dot [rad/s]")
Q, R = CART_POLE_SDF_TRACKER_WEIGHTS
MC_HALF_WIDTHS = np.array([0.3, 0.45, 0.45, 0.75])
ROA_RADIUS_UPPER = 2.0
TEXTBOOK_AGREEMENT = 1e-12
"""Relative agreement of from_multibody's f with the textbook equations."""

WHY_ACCEPTABLE = ("Over seconds of an unstable swing-up the open-loop replay amplifies the "
                  "transcription's error; the tracker closes the loop around it.")


@dataclass(frozen=True)
class CartPoleOutcome:
    """What the abstraction part builds on."""

    plant: Plant
    reference: SolvedReference
    tracker: TwoStageTracker
    settle_s: float


def textbook_cart_pole(x, u):
    """The textbook cart-pole (module docstring) with :data:`SDF_PARAMETERS`, numpy."""
    return cart_pole_vector_field(x, u, SDF_PARAMETERS)


def check_against_textbook(plant: Plant, result, rng) -> None:
    X = rng.uniform(-1.0, 1.0, (1000, 4)) * [1.5, 2 * np.pi, 5.0, 10.0]
    U = rng.uniform(-FORCE_LIMIT, FORCE_LIMIT, (1000, 1))
    ours = plant.f_batch(X, U)
    textbook = np.array(textbook_cart_pole(X.T, U.T)).T
    error = float(np.max(np.abs(ours - textbook) / (1.0 + np.abs(textbook))))
    result.check("cart_pole.sdf (from_multibody) equals the textbook cart-pole (m_c 10, m_p 1, "
                 f"l 0.5) at 1000 random points to {TEXTBOOK_AGREEMENT:.0e}",
                 error <= TEXTBOOK_AGREEMENT, f"max relative difference {error:.2e}")


def swing_up_reference(plant: Plant, sizes) -> SolvedReference:
    """The reference the tracker and the 4-D tube are built on: fixed t_f, multiple shooting.

    ``sizes.starts`` seeded multi-starts (the first the straight line), on
    ``sizes.multistart_workers`` processes; deterministic for given sizes
    (``systems.trajopt.catalog.cart_pole_sdf_reference`` solves the same).
    """
    return solve_reference(cart_pole_sdf_swing_up(plant, False), CART_POLE_SDF_REFERENCE_OPTIONS,
                           "cart-pole", "multiple shooting", sizes.starts,
                           sizes.multistart_workers)


def solve_references(plant: Plant, sizes, result, table) -> list[SolvedReference]:
    """Multiple shooting (cold multi-start) and collocation, fixed and free t_f (warm)."""
    fixed, free = cart_pole_sdf_swing_up(plant, False), cart_pole_sdf_swing_up(plant, True)
    workers = sizes.multistart_workers
    shooting = swing_up_reference(plant, sizes)
    warm = "multiple shooting, fixed t_f"
    collocation = solve_reference(fixed, CollocationOptions(), "cart-pole", "collocation",
                                  sizes.warm_starts, workers, shooting.reference, warm)
    solved = [shooting, collocation,
              solve_reference(free, MultipleShootingOptions(), "cart-pole", "multiple shooting",
                              sizes.warm_starts, workers, shooting.reference, warm),
              solve_reference(free, CollocationOptions(), "cart-pole", "collocation",
                              sizes.warm_starts, workers, collocation.reference,
                              "collocation, fixed t_f")]
    for item in solved:
        table.rows.append(reference_row(item))
        check_reference(result, item, WHY_ACCEPTABLE)
        if item.final_time == "fixed":
            result.compare("cart-pole swing-up (cart_pole.sdf, N = 40, beyond the paper)",
                           f"{item.method} build + solve s of the best start (t_f fixed)",
                           "not in the paper", item.reference.build_s + item.reference.solve_s)
    for item in solved[2:]:
        result.check(f"cart-pole {item.method}: free t_f is cheaper than fixed (integral F^2 + "
                     f"{TIME_WEIGHT:g} t_f at the fixed solution)",
                     item.reference.cost <= _fixed_cost(solved, item) + 1e-6,
                     f"{item.reference.cost:.1f} <= {_fixed_cost(solved, item):.1f}")
    return solved


def _fixed_cost(solved, item) -> float:
    fixed = next(s for s in solved if s.method == item.method and s.final_time == "fixed")
    return fixed.reference.cost + TIME_WEIGHT * fixed.reference.t_f


def run_cart_pole(config, sizes, out, result, tables) -> CartPoleOutcome:
    """References, tracker, Monte-Carlo (saturated and not), region of attraction, figures."""
    reference_table, mc_table = tables
    plant = cart_pole_sdf(FORCE_LIMIT)
    result.notes.append(f"cart_pole.sdf gives the cart force no effort limit "
                        f"(Plant.from_multibody: unbounded); |F| <= {FORCE_LIMIT:g} N is imposed "
                        f"as the plant's input box, the references use |F| <= "
                        f"{REFERENCE_FORCE_LIMIT:g} N, the track is |p| <= {TRACK_HALF_LENGTH} m.")
    check_against_textbook(plant, result, config.rng(1))
    solved = solve_references(plant, sizes, result, reference_table)
    config.report("beyond: cart-pole", 1, 4)
    result.figures.append(figures.references(solved, STATE_NAMES, ("F [N]",), "cart-pole swing-up",
                                             out / "cart_pole_references.png"))
    base = solved[0]
    tracker = design_two_stage_tracker(plant, base.reference, TwoStageTrackerOptions(Q=Q, R=R))
    tracker.save(out / "cart_pole_tracker.npz")
    settle = settle_time(tracker, plant)
    judge = TrackingJudge.for_tracker(tracker, SUCCESS_TOLERANCE,
                                      path_constraints=(cart_pole_track_constraint(),))
    samples = samples_around_reference(base.reference, MC_HALF_WIDTHS, sizes.cart_pole_runs,
                                       config.rng(2), base.reference.t_f + settle)
    outcomes = {}
    for saturate in (True, False):
        factory = TrackingClosedLoopFactory(plant=plant, tracker=tracker.with_saturation(saturate))
        kind = f"|F| <= {FORCE_LIMIT:g} (saturated)" if saturate else "unsaturated"
        outcomes[saturate] = run_monte_carlo(factory, judge, samples, monte_carlo_options(
            keep=min(60, sizes.cart_pole_runs)), config.progress, f"cart-pole {kind}")
        mc_table.rows.append(monte_carlo_row("cart-pole", f"from x_ref(0), {kind}, track "
                                             f"|p| <= {TRACK_HALF_LENGTH}", "box " +
                                             half_widths(MC_HALF_WIDTHS), outcomes[saturate]))
    _judge(result, outcomes)
    config.report("beyond: cart-pole", 2, 4)
    result.figures.append(figures.closed_loop_runs(
        base.reference, outcomes[True], STATE_NAMES, ("F [N]",), "cart-pole, saturated tracker",
        out / "cart_pole_runs.png"))
    record_safely(result, lambda: animate_runs(
        cart_pole_scene(), outcomes[True].trajectories[:2], out / "animation_cart_pole.html",
        f"cart_pole.sdf: saturated two-stage tracker (|F| <= {FORCE_LIMIT:g} N), runs 0 and 1"))
    _region_of_attraction(config, sizes, plant, tracker, judge, base, settle, out, result)
    config.report("beyond: cart-pole", 4, 4)
    result.compare("cart-pole (cart_pole.sdf, beyond the paper)",
                   f"tracker runs converged (saturated |F| <= {FORCE_LIMIT:g}, track kept)",
                   "not in the paper", converged(outcomes[True]))
    return CartPoleOutcome(plant, base, tracker, settle)


def _judge(result, outcomes) -> None:
    saturated = outcomes[True]
    result.check("cart-pole: saturated tracker converges from every sample and keeps the track",
                 saturated.success_rate >= 0.99 and saturated.num_errors == 0,
                 f"{converged(saturated)} converged, {saturated.num_errors} errors")
    top = float(np.nanmax(saturated.metric("max_abs_input")))
    result.check(f"cart-pole: the saturated loop never commands |F| > {FORCE_LIMIT:g}",
                 top <= FORCE_LIMIT + 1e-9, f"max |F| = {top:.3f}")
    bound = outcomes[False].input_bound_summary()
    result.notes.append(f"cart-pole, unsaturated law on the same samples: {bound.describe()}; "
                        f"{converged(outcomes[False])} converged.")


def _region_of_attraction(config, sizes, plant, tracker, judge, base, settle, out,
                          result) -> None:
    reference = base.reference
    starts = np.linspace(reference.t0, reference.t_f, sizes.roa_start_times + 1)[:-1]
    options = RegionOfAttractionOptions(samples_per_trial=sizes.roa_samples,
                                        radius_upper=ROA_RADIUS_UPPER,
                                        bisection_steps=sizes.roa_steps, region="ball",
                                        settle_time=settle)
    factory = TrackingClosedLoopFactory(plant=plant, tracker=tracker)
    estimate = estimate_radii(factory, judge, reference, starts, config.rng(3), options,
                              replace(monte_carlo_options(), chunk_size=10), config.progress,
                              "cart-pole region of attraction")
    config.report("beyond: cart-pole", 3, 4)
    result.figures.append(figures.funnel(reference, estimate, STATE_NAMES,
                                         "cart-pole, saturated tracker",
                                         out / "cart_pole_funnel.png"))
    result.tables.append(_roa_table(estimate))
    result.check("cart-pole: the sampled region of attraction is not empty at any start time",
                 bool(np.all(estimate.radii > 0)),
                 "r(t') = " + ", ".join(f"{r:.3g}" for r in estimate.radii))


def _roa_table(estimate) -> Table:
    rows = [[float(t), float(r), "none failed" if np.isinf(x) else float(x)]
            for t, r, x in zip(estimate.start_times, estimate.radii, estimate.rejected,
                               strict=True)]
    return Table("Cart-pole: sampled region of attraction along the reference (saturated)",
                 ["t'", "largest converging radius", "smallest failing radius"], rows,
                 note=f"Ball |x - x_ref(t')|_2 <= r in the raw state (m, rad, m/s, rad/s): "
                      "estimate_radii draws unit directions in the Euclidean ball and has no "
                      f"per-state scale. {estimate.runs} runs, {estimate.wall_s:.1f} s. A sampled "
                      "estimate, not a certificate.")
