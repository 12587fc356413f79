"""Drake's ``QuadrotorPlant`` (12 states, 4 rotor forces): a point-to-point reference and LQR.

``Plant.from_system(QuadrotorPlant())``: state (x, y, z, roll, pitch, yaw) and
their rates, inputs the four propeller forces; the model has no input limits,
0 <= F_i <= ``FORCE_LIMIT`` is imposed. Reference: hover at the origin to
hover at ``GOAL_POSITION``, t_f = ``FINAL_TIME`` fixed, min integral |F|^2
(mostly the hover thrust m g / 4 per rotor; the problem's cost is u'Ru, not
|u - u_hover|^2) with F(t_f) = hover, by collocation and multiple shooting.

The stage-1 LQR at the goal hover (A, B by automatic differentiation of the
compiled symbolic f, S > 0 and Re(eig(A - BK)) < 0 checked) is tested in
closed loop from a box around the goal hover, and the two-stage tracker
(stage 2 is a 12 x 12 Riccati ODE) from a box around the start. This is the
12-state case where trajectory optimization and LQR work; an abstraction is
not: a 12-D grid of 10 cells per side is refused before anything is
allocated (MemoryLimitError), which the study checks too.
"""

from __future__ import annotations

import time

import numpy as np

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
from systems.abcd import AbstractionOptions, PlantAbstractionOptions, UniformGrid, abstract_plant
from systems.box import Box
from systems.errors import MemoryLimitError
from systems.lqr import TwoStageTrackerOptions, design_stage1, design_two_stage_tracker
from systems.plants import Plant
from systems.plants.quadrotor import quadrotor, quadrotor_hover_force
from systems.trajopt import CollocationOptions, MultipleShootingOptions, TrajectoryProblem

STATE_NAMES = ("x [m]", "y [m]", "z [m]", "roll", "pitch", "yaw", "x_dot", "y_dot", "z_dot",
               "roll_dot", "pitch_dot", "yaw_dot")
INPUT_NAMES = tuple(f"F{k + 1} [N]" for k in range(4))
FORCE_LIMIT = 4.0
GOAL_POSITION = np.array([1.0, 1.0, 0.5])
FINAL_TIME = 3.0
SEGMENTS = 30
Q = np.eye(12)
R = np.eye(4)
GOAL_HALF_WIDTHS = np.array([0.2] * 3 + [0.2] * 3 + [0.2] * 6)
START_HALF_WIDTHS = np.array([0.05] * 3 + [0.05] * 3 + [0.05] * 6)
WHY_ACCEPTABLE = "The quadrotor is unstable in open loop; the LQR closes the loop."


def quadrotor_plant() -> tuple[Plant, float]:
    """The plant (``systems.plants.quadrotor``) and its hover force per rotor m g / 4."""
    return quadrotor(FORCE_LIMIT), quadrotor_hover_force()


def run_quadrotor(config, sizes, out, result, tables) -> None:
    reference_table, mc_table = tables
    plant, hover = quadrotor_plant()
    goal = np.concatenate([GOAL_POSITION, np.zeros(9)])
    problem = TrajectoryProblem(plant=plant, num_segments=SEGMENTS, initial_state=np.zeros(12),
                                goal_state=goal, final_time=FINAL_TIME,
                                final_input=np.full(4, hover), name="quadrotor_point_to_point")
    solved = [solve_reference(problem, options, "quadrotor", method, 1, 1)
              for method, options in (("collocation", CollocationOptions()),
                                      ("multiple shooting", MultipleShootingOptions()))]
    for item in solved:
        reference_table.rows.append(reference_row(item))
        check_reference(result, item, WHY_ACCEPTABLE)
    result.figures.append(figures.references(solved, STATE_NAMES, INPUT_NAMES,
                                             "quadrotor point to point",
                                             out / "quadrotor_references.png"))
    config.report("beyond: quadrotor", 1, 3)
    stage1 = design_stage1(plant, goal, np.full(4, hover), Q, R)
    result.check("quadrotor: stage-1 LQR at the goal hover is stabilizing, S > 0",
                 bool(np.max(stage1.closed_loop_eigenvalues.real) < 0
                      and np.min(np.linalg.eigvalsh(stage1.S)) > 0),
                 f"max Re(eig(A - BK)) = {np.max(stage1.closed_loop_eigenvalues.real):.3f}")
    reference = solved[1].reference
    start = time.perf_counter()
    tracker = design_two_stage_tracker(plant, reference, TwoStageTrackerOptions(Q=Q, R=R))
    design_s = time.perf_counter() - start
    result.check("quadrotor: the tracker's stage 1 is the LQR designed alone",
                 np.allclose(tracker.K_stage1, stage1.K, rtol=1e-9, atol=1e-12),
                 f"max |K difference| = {np.max(np.abs(tracker.K_stage1 - stage1.K)):.1e}")
    settle = settle_time(tracker, plant)
    judge = TrackingJudge.for_tracker(tracker, SUCCESS_TOLERANCE)
    factory = TrackingClosedLoopFactory(plant=plant, tracker=tracker)
    experiments = (("stage-1 LQR from the goal hover box", GOAL_HALF_WIDTHS, reference.t_f),
                   ("two-stage tracker from x_ref(0)", START_HALF_WIDTHS, reference.t0))
    for k, (name, half, t_start) in enumerate(experiments):
        samples = samples_around_reference(reference, half, sizes.quadrotor_runs,
                                           config.rng(30 + k), reference.t_f + settle,
                                           start_time=t_start)
        outcome = run_monte_carlo(factory, judge, samples, monte_carlo_options(
            keep=min(30, sizes.quadrotor_runs)), config.progress, f"quadrotor {name}")
        mc_table.rows.append(monte_carlo_row("quadrotor", name + f" (Riccati design "
                                             f"{design_s:.1f} s)", "box " + half_widths(half),
                                             outcome))
        result.check(f"quadrotor: {name} converges", outcome.success_rate >= MIN_SUCCESS_RATE
                     and outcome.num_errors == 0, f"{converged(outcome)} converged")
        if k == 0:
            result.compare("quadrotor (QuadrotorPlant, 12 states, beyond the paper)",
                           "stage-1 LQR runs converged", "not in the paper", converged(outcome))
        else:
            result.figures.append(figures.closed_loop_runs(
                reference, outcome, STATE_NAMES, INPUT_NAMES, "quadrotor, two-stage tracker",
                out / "quadrotor_runs.png"))
    config.report("beyond: quadrotor", 2, 3)
    _abstraction_refused(plant, result)
    config.report("beyond: quadrotor", 3, 3)


def _abstraction_refused(plant: Plant, result) -> None:
    grid = UniformGrid.from_box(Box(-np.ones(12), np.ones(12)), np.full(12, 0.2))
    inputs = UniformGrid.from_box(plant.input_box, np.full(4, 1.0))
    start = time.perf_counter()
    try:
        abstract_plant(plant, grid, inputs, PlantAbstractionOptions(AbstractionOptions(tau=0.1)))
        refused, message = False, "it was not refused"
    except MemoryLimitError as error:
        refused, message = True, str(error).split(";")[0]
    result.check("quadrotor: a 12-D abstraction (11 cells per side) is refused before "
                 "allocating", refused, f"{message} ({time.perf_counter() - start:.4f} s)")
