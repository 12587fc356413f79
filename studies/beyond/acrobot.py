"""The acrobot twice -- Drake's ``AcrobotPlant`` and ``Acrobot.urdf`` -- swung up and tracked.

``Plant.from_system(AcrobotPlant())`` and
``Plant.from_multibody("package://drake/examples/acrobot/Acrobot.urdf")`` must
be the same plant: f and its Jacobians are compared at random points, and the
Monte-Carlo runs of the tracker designed on the first are repeated, on the
same samples, with the second in the loop (final states must agree). Neither
model gives the elbow an effort limit; |tau| <= ``TORQUE_LIMIT`` is imposed
as both plants' input box, which bounds the reference and where the tracker
saturates (the reference found needs much less, see its max |u|).

Swing-up (0, 0, 0, 0) -> (pi, 0, 0, 0), min integral tau^2 with tau(t_f) = 0,
t_f = ``FINAL_TIME``, by multiple shooting (RK4, ``SUBSTEPS`` substeps per
segment) from seeded multi-starts. The optimum matters to the tracker: the
straight-line start ends in a costlier local optimum whose tracker does not
converge from every sample of the same box; the fourth start, a pumping
rollout, reaches the cheaper optimum, tracked from all of them. Hermite-Simpson
collocation was tried: its open-loop replay misses the goal by radians (the
acrobot amplifies the transcription's error over the swing-up), so it is not
used here.
"""

from __future__ import annotations

import numpy as np

from diagrams.animation import acrobot_scene, animate_runs
from diagrams.closed_loop import TrackingClosedLoopFactory
from diagrams.initial_states import samples_around_reference
from diagrams.monte_carlo import run_monte_carlo
from diagrams.tracking_judge import TrackingJudge
from studies.beyond import figures
from studies.beyond.common import (
    MIN_SUCCESS_RATE,
    SUCCESS_TOLERANCE,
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
from systems.lqr import TwoStageTrackerOptions, design_two_stage_tracker
from systems.plants import Plant
from systems.plants.acrobot import STATE_NAMES, acrobot_system, acrobot_urdf
from systems.trajopt import MultipleShootingOptions, TrajectoryProblem

TORQUE_LIMIT = 20.0
FINAL_TIME = 3.0
SEGMENTS = 50
SUBSTEPS = 6
Q = np.diag([10.0, 10.0, 1.0, 1.0])
R = np.array([[0.1]])
MC_HALF_WIDTHS = np.array([0.1, 0.1, 0.2, 0.2])
AGREEMENT = 1e-10
"""Relative agreement of the two acrobots' f and Jacobians at random points."""
TRAJECTORY_AGREEMENT = 1e-6
"""|x_final(AcrobotPlant) - x_final(Acrobot.urdf)| over the same closed-loop runs."""

ACROBOT_WORKERS = 2
"""Processes of the acrobot's multi-start (each solve takes seconds; quick mode too)."""

WHY_ACCEPTABLE = ("The acrobot amplifies the transcription's RK4 error over the swing-up; the "
                  "tracker closes the loop around it.")


def acrobot_plants() -> tuple[Plant, Plant]:
    """``AcrobotPlant`` and ``Acrobot.urdf`` (``systems.plants.acrobot``), |tau| <= TORQUE_LIMIT."""
    return acrobot_system(TORQUE_LIMIT), acrobot_urdf(TORQUE_LIMIT)


def check_agreement(system: Plant, urdf: Plant, rng, result) -> None:
    X = rng.uniform(-1.0, 1.0, (1000, 4)) * [np.pi, np.pi, 6.0, 6.0]
    U = rng.uniform(-TORQUE_LIMIT, TORQUE_LIMIT, (1000, 1))
    a, b = system.f_batch(X, U), urdf.f_batch(X, U)
    error = float(np.max(np.abs(a - b) / (1.0 + np.abs(a))))
    result.check(f"acrobot: AcrobotPlant (from_system) and Acrobot.urdf (from_multibody) give "
                 f"the same f at 1000 random points to {AGREEMENT:.0e}", error <= AGREEMENT,
                 f"max relative difference {error:.2e}")
    worst = 0.0
    for x, u in zip(X[:50], U[:50], strict=True):
        for J_system, J_urdf in zip(system.jacobians(x, u), urdf.jacobians(x, u), strict=True):
            worst = max(worst, float(np.max(np.abs(J_system - J_urdf) / (1.0 + np.abs(J_system)))))
    result.check(f"acrobot: the two plants' Jacobians agree at 50 random points to "
                 f"{AGREEMENT:.0e}", worst <= AGREEMENT, f"max relative difference {worst:.2e}")


def swing_up_problem(plant: Plant) -> TrajectoryProblem:
    return TrajectoryProblem(
        plant=plant, num_segments=SEGMENTS, initial_state=np.zeros(4),
        goal_state=np.array([np.pi, 0.0, 0.0, 0.0]), final_time=FINAL_TIME,
        final_input=np.zeros(1), name="acrobot_swing_up")


def run_acrobot(config, sizes, out, result, tables) -> None:
    reference_table, mc_table = tables
    system, urdf = acrobot_plants()
    result.notes.append(f"Neither AcrobotPlant nor Acrobot.urdf limits the elbow torque; "
                        f"|tau| <= {TORQUE_LIMIT:g} N m is imposed (reference and tracker).")
    check_agreement(system, urdf, config.rng(20), result)
    solved = solve_reference(swing_up_problem(system), MultipleShootingOptions(substeps=SUBSTEPS),
                             "acrobot", "multiple shooting", sizes.acrobot_starts,
                             ACROBOT_WORKERS)
    reference_table.rows.append(reference_row(solved))
    check_reference(result, solved, WHY_ACCEPTABLE)
    config.report("beyond: acrobot", 1, 3)
    result.figures.append(figures.references([solved], STATE_NAMES, ("tau [N m]",),
                                             "acrobot swing-up (AcrobotPlant)",
                                             out / "acrobot_reference.png"))
    reference = solved.reference
    tracker = design_two_stage_tracker(system, reference, TwoStageTrackerOptions(Q=Q, R=R))
    tracker.save(out / "acrobot_tracker.npz")
    settle = settle_time(tracker, system)
    samples = samples_around_reference(reference, MC_HALF_WIDTHS, sizes.acrobot_runs,
                                       config.rng(21), reference.t_f + settle)
    judge = TrackingJudge.for_tracker(tracker, SUCCESS_TOLERANCE)
    outcomes = {}
    for plant, mismatch in ((system, False), (urdf, True)):
        factory = TrackingClosedLoopFactory(plant=plant, tracker=tracker,
                                            allow_identity_mismatch=mismatch)
        outcomes[plant.name] = run_monte_carlo(factory, judge, samples, monte_carlo_options(
            keep=min(60, sizes.acrobot_runs)), config.progress, f"acrobot, {plant.name}")
        mc_table.rows.append(monte_carlo_row(
            "acrobot", f"from x_ref(0), |tau| <= {TORQUE_LIMIT:g}, plant in the loop: "
            f"{plant.name}", "box " + half_widths(MC_HALF_WIDTHS), outcomes[plant.name]))
    config.report("beyond: acrobot", 2, 3)
    ours = outcomes[system.name]
    result.check("acrobot: saturated tracker converges from the samples",
                 ours.success_rate >= MIN_SUCCESS_RATE and ours.num_errors == 0,
                 f"{converged(ours)} converged, {ours.num_errors} errors")
    gap = float(np.max(np.abs(ours.final_states - outcomes[urdf.name].final_states)))
    result.check("acrobot: the same runs with Acrobot.urdf in the loop end in the same states",
                 gap <= TRAJECTORY_AGREEMENT, f"max |x_final difference| = {gap:.2e}")
    result.figures.append(figures.closed_loop_runs(reference, ours, STATE_NAMES, ("tau [N m]",),
                                                   "acrobot, saturated tracker",
                                                   out / "acrobot_runs.png"))
    record_safely(result, lambda: animate_runs(
        acrobot_scene(), ours.trajectories[:2], out / "animation_acrobot.html",
        f"acrobot: saturated two-stage tracker (|tau| <= {TORQUE_LIMIT:g} N m), runs 0 and 1"))
    result.compare("acrobot (AcrobotPlant and Acrobot.urdf, beyond the paper)",
                   f"tracker runs converged (|tau| <= {TORQUE_LIMIT:g})", "not in the paper",
                   converged(ours))
    config.report("beyond: acrobot", 3, 3)
