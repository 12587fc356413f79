"""The paper's problems and paper_reference, which chapters 3 and 4 build on."""

import numpy as np
import pytest

from studies.problems import (
    PAPER_FINAL_TIME,
    make_problem,
    nonlinear3d_transfer,
    paper_reference,
    pendulum_moving_start,
)
from systems.errors import ParameterError


def test_problem_definitions():
    p = pendulum_moving_start()
    np.testing.assert_array_equal(p.initial_state, [-0.5, 3.0])
    np.testing.assert_array_equal(p.goal_state, [np.pi, 0.0])
    assert p.free_final_time and p.time_weight == 0.1
    q = nonlinear3d_transfer(fixed_time=True)
    assert q.final_time == PAPER_FINAL_TIME["nonlinear3d_transfer"] == 11.3
    assert q.time_weight == 0.0
    np.testing.assert_array_equal(q.input_box.upper, [5.0])


def test_unknown_problem_name_lists_the_valid_ones():
    with pytest.raises(ParameterError, match="pendulum_swing_up"):
        make_problem("cart_pole")


@pytest.mark.parametrize("name", sorted(PAPER_FINAL_TIME))
def test_paper_reference_reaches_the_goal(name):
    reference = paper_reference(name)
    problem = make_problem(name)
    np.testing.assert_allclose(reference.x_final, problem.goal_state, atol=1e-6)
    assert reference.method == "collocation" and reference.solver == "snopt"
    assert reference.replay_final_error < 0.2
