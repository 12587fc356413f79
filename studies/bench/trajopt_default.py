"""The default start of ``solve_trajectory`` beside one straight-line solve, in the same run.

Without a guess, ``solve_trajectory`` solves from the straight line and from the held start
(``systems.trajopt.guess.held_start``) and keeps the better (``solve_default_starts``). Per
case this measures both calls, interleaved, as wall time around the call (build, solve,
replay): the default's cost and quality beside the straight line's, and the ratio of their
median times. Cases: the paper's three problems (t_f fixed and free), the cart-pole swing-up
by Hermite-Simpson in both input forms, the acrobot (Drake's ``AcrobotPlant``) and the
cart-pole of the model file ``cart_pole.sdf``; quick mode keeps the pendulum swing-up and
the cart-pole by Hermite-Simpson.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from studies.harness.results import StudyResult, Table
from systems.errors import SolverFailedError
from systems.plants.acrobot import acrobot_system
from systems.plants.cart_pole import cart_pole_sdf
from systems.trajopt import (
    CollocationOptions,
    TrajectoryProblem,
    solve_trajectory,
    straight_line,
)
from systems.trajopt.catalog import (
    CART_POLE_SDF_FORCE_LIMIT,
    PROBLEMS,
    cart_pole_sdf_swing_up,
    make_problem,
)

COLUMNS = ["problem", "method", "line cost", "line quality", "default cost", "default quality",
           "default start", "line s", "default s", "default / line"]
CARTPOLE_BASIN = 35.0
"""Below this the cart-pole (t_f = 2.5 s, N = 40) is in the one-and-a-half-pump basin:
34.05 with the first-order-hold input, 33.79 with midpoint inputs; the straight line's is 50.1."""
TIME_TARGET = 3.0
"""The issue's target: the default within 3x one straight-line solve's time."""


def acrobot_swing_up() -> TrajectoryProblem:
    """Drake's AcrobotPlant, |tau| <= 20 N m: (0, 0, 0, 0) -> (pi, 0, 0, 0) in 3 s, N = 50."""
    return TrajectoryProblem(plant=acrobot_system(20.0), num_segments=50,
                             initial_state=np.zeros(4), goal_state=np.array([np.pi, 0, 0, 0]),
                             final_time=3.0, final_input=np.zeros(1), name="acrobot_swing_up")


def default_cases(quick: bool) -> list[tuple[TrajectoryProblem, str, CollocationOptions]]:
    """(problem, method label, options) of one run."""
    hs, midpoint = CollocationOptions(), CollocationOptions(midpoint_input=True)
    cartpole = make_problem("cartpole_swing_up", fixed_time=True)
    out = [(cartpole, "collocation", hs), (cartpole, "collocation_midpoint", midpoint)]
    if quick:
        return [(make_problem("pendulum_swing_up"), "collocation", hs), out[0]]
    for name in PROBLEMS:
        out += [(make_problem(name, fixed_time=fixed), "collocation", hs)
                for fixed in (True, False)]
    sdf = cart_pole_sdf(CART_POLE_SDF_FORCE_LIMIT)
    return out + [(make_problem("cartpole_swing_up"), "collocation", hs),
                  (acrobot_swing_up(), "collocation", hs),
                  (cart_pole_sdf_swing_up(sdf, False), "collocation", hs),
                  (cart_pole_sdf_swing_up(sdf, True), "collocation", hs)]


def _timed(problem, options, guess):
    start = time.perf_counter()
    try:
        reference = solve_trajectory(problem, options, guess)
    except SolverFailedError:
        reference = None
    return reference, time.perf_counter() - start


def measure_default(problem: TrajectoryProblem, label: str, options, repeats: int) -> list:
    """One row of :data:`COLUMNS`: the straight line and the default, interleaved, medians."""
    _timed(problem, options, straight_line(problem))  # warm-up: compiled kernels, caches
    lines, defaults = [], []
    for _ in range(repeats):
        lines.append(_timed(problem, options, straight_line(problem)))
        defaults.append(_timed(problem, options, None))
    line, default = lines[0][0], defaults[0][0]
    line_s = statistics.median(s for _, s in lines)
    default_s = statistics.median(s for _, s in defaults)
    same = line is not None and default is not None and \
        abs(default.cost - line.cost) <= 1e-6 * max(1.0, abs(line.cost))
    start = "" if default is None else "straight line" if same else "held"
    return [problem.name, label, _cost(line), _quality(line), _cost(default), _quality(default),
            start, line_s, default_s, default_s / line_s]


def _cost(reference) -> float:
    return float("nan") if reference is None else reference.cost


def _quality(reference) -> str:
    return "raised" if reference is None else reference.quality


def default_table(quick: bool, repeats: int, result: StudyResult) -> Table:
    """The table of the module docstring, with its checks on ``result``."""
    rows = [measure_default(problem, label, options, repeats)
            for problem, label, options in default_cases(quick)]
    for row in rows:
        name, label, line_cost, line_quality, cost, quality = row[:6]
        if line_quality in ("solved", "acceptable"):
            result.check(f"default start on {name} {label}: cost no worse than the straight "
                         "line's", quality != "raised" and cost <= line_cost + 1e-9,
                         f"default {cost:.6g} ({quality}), straight line {line_cost:.6g}")
        if name == "cartpole_swing_up_fixed_time":
            result.check(f"default start on {name} {label}: the better basin",
                         cost < CARTPOLE_BASIN, f"cost {cost:.6g} (straight line "
                         f"{line_cost:.6g})")
    cart = [row for row in rows if row[0] == "cartpole_swing_up_fixed_time"]
    return Table(
        f"The default start (straight line and held start, the better kept) beside one "
        f"straight-line solve, median of {repeats}", COLUMNS, rows,
        note="Wall time of each call (build, solve, replay), interleaved in this run. The "
             "issue's targets on the cart-pole (Hermite-Simpson, N = 40, t_f = 2.5 s): the "
             f"better basin within {TIME_TARGET:g}x one solve: "
             + "; ".join(f"{row[1]} cost {row[4]:.4g} at {row[9]:.2f}x" for row in cart)
             + ". Its optimum in that basin is 34.05 with the first-order-hold input (the "
               "default form) and 33.79 with midpoint inputs (CasADi's and OptimTraj's "
               "form): the 34.0 of the issue is met by the midpoint form only.")
