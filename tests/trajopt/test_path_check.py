"""Path constraints between knots: the dense check finds the cut, more points and a margin
make the constraint hold."""

import dataclasses

import numpy as np
import pytest

from systems.box import Box
from systems.errors import ParameterError
from systems.plants.plant import Plant
from systems.trajopt import (
    CollocationOptions,
    MultipleShootingOptions,
    OrthogonalCollocationOptions,
    SingleShootingOptions,
    TrajectoryProblem,
    circular_obstacle,
    guess_from_samples,
    solve_trajectory,
)
from systems.trajopt.path_check import PATH_TOLERANCE, path_violations

RADIUS = 0.3
CENTER = (0.75, 0.0)


def planar_double_integrator(x, u):
    return [x[2], x[3], u[0], u[1]]


PLANT = Plant("planar_double_integrator", planar_double_integrator, ("px", "py", "vx", "vy"),
              ("ax", "ay"), Box([-np.inf] * 2, [np.inf] * 2))


def _problem(points: int = 0, margin: float = 0.0) -> TrajectoryProblem:
    """Rest to rest from (0, 0) to (2, 0) in 2 s past a disc on the straight line."""
    return TrajectoryProblem(
        plant=PLANT, num_segments=10, initial_state=np.zeros(4),
        goal_state=np.array([2.0, 0.0, 0.0, 0.0]), final_time=2.0,
        path_constraints=(circular_obstacle(CENTER, RADIUS, margin=margin),),
        path_points_per_segment=points, name="planar_obstacle")


BELOW = guess_from_samples([0.0, 1.0, 2.0], [[0, 1, 2], [0, -0.5, 0], [1, 1, 1], [0, 0, 0]],
                           np.zeros((2, 3)))
"""Pass below the disc."""


def test_legendre_reference_cuts_4_mm_into_the_disc_between_its_points():
    reference = solve_trajectory(_problem(), OrthogonalCollocationOptions(), BELOW)
    depth = reference.path_violation / (2 * RADIUS)  # h = d^2 - r^2 ~ -2 r delta
    assert 3e-3 < depth < 5e-3
    assert reference.quality == "acceptable"
    assert "path constraint obstacle[0] violated" in reference.quality_detail
    knots = reference.x(np.linspace(0, 2, 11))  # at the segment knots it holds
    assert np.min(np.hypot(knots[0] - CENTER[0], knots[1] - CENTER[1])) >= RADIUS - 1e-7
    worst = min(path_violations(reference, _problem()), key=lambda v: v.value)
    assert worst.on in ("reference", "replay") and 0.0 < worst.time < 2.0


@pytest.mark.parametrize("options", [CollocationOptions(), OrthogonalCollocationOptions(),
                                     MultipleShootingOptions()],
                         ids=["collocation", "legendre", "multiple_shooting"])
def test_more_points_shrink_the_cut_and_a_margin_removes_it(options):
    coarse = solve_trajectory(_problem(0), options, BELOW)
    fine = solve_trajectory(_problem(3), options, BELOW)
    assert fine.path_violation < 0.5 * coarse.path_violation
    held = solve_trajectory(_problem(3, margin=2.0 * fine.path_violation), options, fine)
    assert held.path_violation <= PATH_TOLERANCE
    assert held.quality == "solved"


def test_points_need_substeps_they_divide_and_are_refused_by_single_shooting():
    with pytest.raises(ParameterError, match="must divide"):
        solve_trajectory(_problem(2), MultipleShootingOptions(substeps=4), BELOW)
    with pytest.raises(ParameterError, match="single shooting"):
        solve_trajectory(_problem(1), SingleShootingOptions(), BELOW)


def test_no_path_constraints_no_violation_figure():
    problem = dataclasses.replace(_problem(), path_constraints=())
    assert np.isnan(solve_trajectory(problem, CollocationOptions()).path_violation)
