"""Mesh refinement: the replay error falls below the requested tolerance, N is reported."""

import pytest

from systems.errors import ParameterError
from systems.trajopt import CollocationOptions, RefinementOptions, refine_mesh
from systems.trajopt.catalog import make_problem, pendulum_swing_up


@pytest.mark.parametrize("problem, tolerance", [
    (pendulum_swing_up(num_segments=10, fixed_time=True), 1e-4),
    (make_problem("cartpole_swing_up", 40, fixed_time=True), 5e-3),
], ids=["pendulum", "cartpole"])
def test_replay_error_below_the_tolerance(problem, tolerance):
    result = refine_mesh(problem, CollocationOptions(), RefinementOptions(tolerance=tolerance))
    first, last = result.steps[0], result.steps[-1]
    assert first.replay_error > tolerance  # the coarse mesh did not meet it
    assert result.reached and last.replay_error <= tolerance
    assert result.reference.replay_final_error == last.replay_error
    assert result.num_segments == result.reference.num_segments > problem.num_segments
    assert [s.num_segments for s in result.steps] == [
        problem.num_segments * 2**i for i in range(len(result.steps))]


def test_stops_at_max_segments_and_says_so():
    problem = pendulum_swing_up(num_segments=10, fixed_time=True)
    result = refine_mesh(problem, CollocationOptions(),
                         RefinementOptions(tolerance=1e-12, max_segments=20))
    assert not result.reached and result.num_segments == 20


def test_options_are_validated():
    with pytest.raises(ParameterError, match="RefinementOptions.tolerance"):
        RefinementOptions(tolerance=0.0)
    with pytest.raises(ParameterError, match="RefinementOptions.growth"):
        RefinementOptions(growth=1.0)
