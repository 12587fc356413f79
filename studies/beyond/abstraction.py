r"""A 4-D abstraction-based controller for the cart-pole of ``cart_pole.sdf``, around the upright.

Reach-avoid in a tube (paper Sec. 4.2, GAMARA's workspace) around the last
``Sizes.abcd_window`` seconds of the cart-pole swing-up: the domain is the
tube (every other cell is avoided), the goal the cells inside the box
x_ref(t_f) +- n eta around the upright (0, pi, 0, 0). The disturbance enters
additively on the accelerations, |w| <= ``DISTURBANCE`` (eq. 4.0.1). No L(u)
is written by hand: the plant from ``Plant.from_multibody`` has none, so
``abstract_plant`` uses the bound derived by interval arithmetic on the
symbolic Jacobian, set here beside the largest Jacobian entries sampled over
the same box (a lower bound on any sound L, and a soundness check).

The controller is refined to the lookup LeafSystem, checked by
``verify_controller`` (fine RK4 of the true dynamics under admissible
disturbances from points in and on the corners of winning cells, nothing of
the abstraction used), and run in Drake closed loops -- disturbed plant,
lookup controller, uniform and vertex disturbances held over each tau --
from x_ref(t_start) and from random winning cells. A reach controller
promises the goal and nothing after, so the goal box is also handed to the
stage-1 LQR of the tracker: runs from random points of the goal box under
u = u_f - K_inf (x - x_f), saturated, must converge.

A safety (or reach-and-stay) controller on a box around the upright was
tried first: at 893,730 cells (eta = (0.02, 0.02, 0.08, 0.12), w = 0,
tau = 0.02-0.05 s) its greatest fixed point was empty -- the quantization of
an unstable 4-D plant on a uniform grid needs a finer grid than fits here.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from diagrams.abcd_loop import AbcdClosedLoopFactory, AbcdJudge, CellRegion
from diagrams.animation import animate_runs, cart_pole_scene
from diagrams.closed_loop import TrackingClosedLoopFactory
from diagrams.disturbance import BoundedDisturbance
from diagrams.initial_states import samples_around_reference
from diagrams.monte_carlo import MonteCarloSamples, run_monte_carlo
from diagrams.tracking_judge import TrackingJudge
from studies.beyond import figures
from studies.beyond.common import SUCCESS_TOLERANCE, monte_carlo_options
from studies.harness.animations import record_safely
from studies.harness.metadata import peak_rss_mb
from studies.harness.results import Table, split_table
from systems.abcd import (
    Controller,
    SynthesisOptions,
    abstract_plant,
    solve_reach,
    verify_controller,
)
from systems.abcd.catalog import (
    CART_POLE_DISTURBANCE as DISTURBANCE,
)
from systems.abcd.catalog import (
    CART_POLE_ETA as ETA,
)
from systems.abcd.catalog import (
    CART_POLE_SUBSTEPS as SUBSTEPS,
)
from systems.abcd.catalog import (
    CART_POLE_TAU as TAU,
)
from systems.abcd.catalog import (
    cart_pole_tube_case,
)
from systems.abcd.plant_abstraction import default_growth_box
from systems.box import Box

STEPS_PER_SAMPLE = 10
"""Closed-loop runs log (and judge) at least every tau / 10."""
JACOBIAN_SAMPLES = 5000
STATE_NAMES = ("p [m]", "theta [rad]", "p_dot [m/s]", "theta_dot [rad/s]")


def run_abstraction(config, sizes, out, result, cart_pole) -> None:
    """Tube, abstraction, reach-avoid synthesis, verification, closed loops, LQR hand-over."""
    plant, reference = cart_pole.plant, cart_pole.reference.reference
    window = sizes.abcd_window
    setup = cart_pole_tube_case(plant, reference, window, sizes.abcd_radius_cells,
                                sizes.abcd_input_step)
    tube, inputs, domain, options = setup.tube, setup.input_grid, setup.domain, setup.options
    start = time.perf_counter()
    abstraction = abstract_plant(plant, tube.grid, inputs, options, domain=domain,
                                 executor=config.executor)
    abstraction_s = time.perf_counter() - start
    start = time.perf_counter()
    least_effort = SynthesisOptions(input_cost=np.sum(abstraction.inputs**2, axis=1))
    synthesis = solve_reach(abstraction, tube.goal, options=least_effort)
    synthesis_s = time.perf_counter() - start
    controller = Controller.from_synthesis(abstraction, synthesis)
    controller.save(out / "cart_pole_abcd_controller.npz")
    controller = Controller.load(out / "cart_pole_abcd_controller.npz")  # the checked round trip
    config.report("beyond: 4-D abstraction", 1, 4)
    verification = verify_controller(plant, abstraction, controller,
                                     samples=sizes.verify_samples, disturbance=DISTURBANCE,
                                     rng=config.rng(5))
    config.report("beyond: 4-D abstraction", 2, 4)
    x_start = tube.node_states[0]
    value = int(controller.lookup(x_start[None, :])[2][0])
    result.tables.extend(_abstraction_table(tube, abstraction, synthesis, controller, value,
                                            verification, abstraction_s, synthesis_s, window))
    result.check("cart-pole 4-D: x_ref(t_f - window) wins", value >= 0, f"V = {value}")
    result.check("cart-pole 4-D: verify_controller finds no violation",
                 verification.violations == 0 and verification.checked > 0,
                 verification.summary())
    runs = _closed_loops(config, sizes, plant, controller, tube, out, result)
    config.report("beyond: 4-D abstraction", 3, 4)
    _handover(config, sizes, cart_pole, tube, result)
    result.tables.append(_growth_bound_table(plant, tube, abstraction, domain, config, result))
    config.report("beyond: 4-D abstraction", 4, 4)
    label = (f"cart-pole 4-D abstraction (tube, |w| <= {tuple(DISTURBANCE.tolist())}, derived "
             "L(u), beyond the paper)")
    result.compare(label, "abstraction + synthesis s", "not in the paper",
                   abstraction_s + synthesis_s)
    result.compare(label, "verify_controller violations", "not in the paper",
                   f"{verification.violations} of {verification.checked}")
    result.compare(label, "disturbed closed-loop runs meeting reach-avoid", "not in the paper",
                   f"{runs[0]}/{runs[1]}")


def _abstraction_table(tube, abstraction, synthesis, controller, value, verification,
                       abstraction_s, synthesis_s, window) -> list[Table]:
    row = [f"last {window:g} s of the swing-up", tube.num_cells, abstraction.num_inputs,
           abstraction.num_transitions, abstraction.bytes_per_transition, abstraction_s,
           synthesis_s, peak_rss_mb(), synthesis.num_winning, synthesis.num_goal,
           controller.num_winning, value, verification.summary()]
    return split_table(
        "Cart-pole 4-D abstraction: reach-avoid in a tube around the upright (derived L(u))",
        ["tube", "cells", "inputs", "transitions", "bytes / transition", "abstraction s",
         "synthesis s", "peak RSS MB (process)", "winning cells (with goal)", "goal cells",
         "controller cells", "V(x_ref(t_start))", "verification"], [row], ["tube"],
        [("size and result", ["cells", "inputs", "transitions", "winning cells (with goal)",
                              "goal cells", "controller cells", "V(x_ref(t_start))",
                              "verification"]),
         ("cost", ["bytes / transition", "abstraction s", "synthesis s",
                   "peak RSS MB (process)"])],
        note=f"tau = {TAU} s ({SUBSTEPS} RK4 substeps), eta = {tuple(ETA.tolist())}, tube "
             f"half-width {tube.delta.tolist()}, inputs every "
             f"{abstraction.inputs[1, 0] - abstraction.inputs[0, 0]:g} N in the plant's box, "
             f"|w| <= {tuple(DISTURBANCE.tolist())}; the goal is the box x_ref(t_f) +- "
             f"{tube.delta.tolist()} ({tube.goal_box}). Verification: verify_controller, the "
             "true dynamics by a fine RK4 under random and vertex disturbances from points in "
             "and on the corners of winning cells.")


def _closed_loops(config, sizes, plant, controller, tube, out, result) -> tuple[int, int]:
    """Disturbed closed loops from x_ref(t_start) and random winning cells; (runs meeting the
    controller's guarantee, runs)."""
    rng = config.rng(6)
    cells = controller.cells[controller.value > 0]
    chosen = np.sort(rng.choice(cells, size=min(sizes.abcd_runs - 1, cells.size), replace=False))
    x0 = np.vstack([tube.node_states[:1], controller.grid.centers(chosen)])
    values = controller.lookup(x0)[2].astype(float)
    x0 = x0[values >= 0]  # x_ref(t_start) is judged by its own check
    values = values[values >= 0]
    judge = AbcdJudge.for_controller(controller, CellRegion(tube.grid, tube.domain),
                                     CellRegion(tube.grid, tube.goal))
    table = Table("Cart-pole 4-D: disturbed closed loops of the lookup controller (Drake)",
                  ["disturbance", "runs", "sampled guarantee met (reach-avoid at t = k tau)",
                   "success (continuous time)",
                   "samples outside the tube", "max goal sample", "steps outside the tube "
                   "(between samples, not claimed)", "largest step s", "wall s"], [],
                  note="Runs start at x_ref(t_f - window) and at centres of random winning "
                       "cells and last V(x0) + 1 samples; disturbances are held over each "
                       f"tau; every integration step is logged (at most tau / "
                       f"{STEPS_PER_SAMPLE} apart).")
    successes, total, kept = 0, 0, None
    for kind in ("uniform", "vertex"):
        samples = MonteCarloSamples(x0, np.zeros(len(x0)), (values + 1.0) * controller.tau,
                                    rng.integers(0, 2**31 - 1, size=len(x0)))
        factory = AbcdClosedLoopFactory(plant, controller,
                                        BoundedDisturbance(DISTURBANCE, controller.tau, kind))
        outcome = run_monte_carlo(factory, judge, samples, replace(
            monte_carlo_options(keep=min(40, len(x0)), max_step_size=TAU / STEPS_PER_SAMPLE),
            chunk_size=max(1, len(x0) // 4)), config.progress, f"cart-pole 4-D, w {kind}")
        met = outcome.metric("guarantee_met")
        table.rows.append([kind, outcome.num_runs,
                           float(np.nanmean(outcome.metric("sampled_guarantee_met"))),
                           outcome.success_rate,
                           int(np.nansum(outcome.metric("samples_outside_domain"))),
                           float(np.nanmax(outcome.metric("goal_sample"))),
                           int(np.nansum(outcome.metric("steps_outside_domain"))),
                           float(np.nanmax(outcome.metric("largest_gap_s"))), outcome.wall_s])
        result.check(f"cart-pole 4-D (w: {kind}): every run stays in the tube and reaches the "
                     f"goal within V(x0) samples, {controller.guarantee_text}",
                     bool(np.all(met == 1.0)),
                     f"guarantee met in {int(np.count_nonzero(met == 1.0))} of "
                     f"{outcome.num_runs}; success (continuous time) {outcome.success_rate:.3f}")
        successes += int(np.count_nonzero(met == 1.0))
        total += outcome.num_runs
        kept = outcome if kept is None else kept
    result.tables.append(table)
    result.figures.append(figures.abstraction_runs(tube, kept, STATE_NAMES,
                                                   "cart-pole 4-D lookup controller (w uniform)",
                                                   out / "cart_pole_abcd_runs.png"))
    record_safely(result, lambda: animate_runs(
        cart_pole_scene(), kept.trajectories[:1], out / "animation_cart_pole_abcd.html",
        "cart-pole 4-D lookup controller from x_ref(t_f - window), w uniform"))
    return successes, total


def _handover(config, sizes, cart_pole, tube, result) -> None:
    """Runs from the goal box under the stage-1 LQR (t >= t_f: u = u_f - K_inf (x - x_f))."""
    tracker, reference = cart_pole.tracker, cart_pole.reference.reference
    half = 0.5 * (tube.goal_box.upper - tube.goal_box.lower)
    samples = samples_around_reference(reference, half, sizes.handover_runs, config.rng(7),
                                       reference.t_f + cart_pole.settle_s, region="box",
                                       start_time=reference.t_f)
    outcome = run_monte_carlo(TrackingClosedLoopFactory(plant=cart_pole.plant, tracker=tracker),
                              TrackingJudge.for_tracker(tracker, SUCCESS_TOLERANCE), samples,
                              monte_carlo_options(), config.progress, "cart-pole goal box, LQR")
    result.check("cart-pole 4-D: the stage-1 LQR (saturated) takes over from every sampled point "
                 "of the goal box", outcome.success_rate == 1.0,
                 f"{outcome.success_rate:.3f} of {outcome.num_runs} runs from the box "
                 f"x_f +- {np.round(half, 3).tolist()}")


def _growth_bound_table(plant, tube, abstraction, domain, config, result) -> Table:
    """The derived L(u) over the abstraction's growth box beside sampled Jacobian entries."""
    box = default_growth_box(plant, tube.grid, abstraction.inputs, TAU, domain)
    inputs = Box(plant.input_box.lower, plant.input_box.upper)
    derived = plant.growth_bound_matrix(inputs, box)  # the input cell: every input at once
    rng = config.rng(8)
    X = rng.uniform(box.lower, box.upper, (JACOBIAN_SAMPLES, plant.n))
    U = rng.uniform(inputs.lower, inputs.upper, (JACOBIAN_SAMPLES, plant.m))
    sampled = np.full((plant.n, plant.n), -np.inf)
    for x, u in zip(X, U, strict=True):
        A = plant.jacobians(x, u)[0]
        entry = np.abs(A)
        np.fill_diagonal(entry, np.diag(A))  # L_ii bounds D_i f_i from above, not |D_i f_i|
        sampled = np.maximum(sampled, entry)
    rows = []
    names = plant.state_names
    for i in range(plant.n):
        for j in range(plant.n):
            if derived[i, j] != 0.0 or sampled[i, j] > 0.0:
                ratio = derived[i, j] / sampled[i, j] if sampled[i, j] > 0 else float("nan")
                rows.append([f"L[{names[i]}', {names[j]}]", derived[i, j], sampled[i, j], ratio])
    sound = bool(np.all(sampled <= derived + 1e-12))
    result.check("cart-pole 4-D: no sampled Jacobian entry exceeds the derived L(u)", sound,
                 f"{JACOBIAN_SAMPLES} points of the growth box")
    return Table(
        "Cart-pole: L(u) derived by interval arithmetic beside the largest sampled Jacobian entry",
        ["entry", "derived L over the box and the input range", "largest sampled",
         "derived / sampled"],
        rows,
        note=f"Growth box (abstract_plant's default K': the tube's bounding box enlarged by "
             f"tau max|f| + eta): {box}. Off-diagonal entries bound |D_j f_i|, diagonal ones "
             f"D_i f_i from above; sampled at {JACOBIAN_SAMPLES} uniform points of the box and "
             "the input range (a lower bound on any sound L). No hand-written L(u) exists for "
             "this plant: without the derived bound the user would have to write one.")
