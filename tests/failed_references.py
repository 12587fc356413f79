"""References that a real solve judged "failed" or "acceptable", for the tests of the reference
gate (systems/trajopt/reference_gate.py) in every package that designs along a reference.

Both come from ordinary solves of the pendulum swing-up on too coarse a mesh, not from an
edited quality flag: Hermite-Simpson on N = 4 segments converges (SNOPT succeeds) to a
trajectory whose open-loop replay misses the goal by several radians ("failed"); multiple
shooting on N = 3 misses it by a few tenths ("acceptable"); both from the straight line.
"""

import functools

import numpy as np

from systems.trajopt import (
    CollocationOptions,
    MultipleShootingOptions,
    solve_trajectory,
    straight_line,
)
from systems.trajopt.catalog import pendulum_swing_up


@functools.cache
def failed_swing_up():
    """The pendulum swing-up by Hermite-Simpson on 4 segments: quality "failed"."""
    problem = pendulum_swing_up(num_segments=4)
    reference = solve_trajectory(problem, CollocationOptions(), straight_line(problem))
    assert reference.quality == "failed", reference.quality_detail
    assert reference.replay_final_error > 10 * reference.replay_tolerance
    return reference


@functools.cache
def acceptable_swing_up():
    """The pendulum swing-up by multiple shooting on 3 segments: quality "acceptable"."""
    problem = pendulum_swing_up(num_segments=3)
    reference = solve_trajectory(problem, MultipleShootingOptions(), straight_line(problem))
    assert reference.quality == "acceptable", reference.quality_detail
    return reference


GOAL_INPUT = np.zeros(1)
"""u_f at the pendulum's goal (pi, 0) (the coarse references do not end at u = 0)."""
