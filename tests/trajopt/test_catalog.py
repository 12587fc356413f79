"""The paper's problems, the cart-pole, and paper_reference, which chapters 3 and 4 build on."""

import dataclasses

import numpy as np
import pytest

from systems.errors import ParameterError
from systems.plants.cart_pole import cart_pole_sdf, cartpole
from systems.trajopt import CollocationOptions, solve_trajectory
from systems.trajopt.catalog import (
    CART_POLE_SDF_FINAL_TIME,
    CART_POLE_SDF_REFERENCE_FORCE_LIMIT,
    CART_POLE_SDF_TRACK_HALF_LENGTH,
    CARTPOLE_FORCE_LIMIT,
    PAPER_FINAL_TIME,
    REFERENCE_STARTS,
    cart_pole_sdf_swing_up,
    cart_pole_track_constraint,
    cartpole_swing_up,
    make_problem,
    nonlinear3d_transfer,
    paper_reference,
    pendulum_moving_start,
)


def test_problem_definitions():
    p = pendulum_moving_start()
    np.testing.assert_array_equal(p.initial_state, [-0.5, 3.0])
    np.testing.assert_array_equal(p.goal_state, [np.pi, 0.0])
    assert p.free_final_time and p.time_weight == 0.1
    q = nonlinear3d_transfer(fixed_time=True)
    assert q.final_time == PAPER_FINAL_TIME["nonlinear3d_transfer"] == 11.3
    assert q.time_weight == 0.0
    np.testing.assert_array_equal(q.input_box.upper, [5.0])


def test_cartpole_is_the_textbook_model():
    """At theta = pi/2 (pole horizontal), thetadot = 0: xdd = F / (m_c + m_p), and
    thdd = -(m_c + m_p) g / (l (m_c + m_p)) = -g / l; hanging down is an equilibrium."""
    plant = cartpole()
    assert plant.input_box.upper[0] == CARTPOLE_FORCE_LIMIT
    xdot = plant.f([0.0, np.pi / 2, 0.0, 0.0], [1.1])
    np.testing.assert_allclose(xdot, [0.0, 0.0, 1.0, -9.81 / 0.5], atol=1e-12)
    plant.check_equilibrium([0.0, np.pi, 0.0, 0.0], [0.0])
    problem = cartpole_swing_up()
    assert problem.num_segments == 40 and problem.final_time == 2.5
    np.testing.assert_array_equal(problem.final_input, [0.0])
    assert make_problem("cartpole_swing_up").free_final_time


def test_unknown_problem_name_lists_the_valid_ones():
    with pytest.raises(ParameterError, match="cartpole_swing_up.*pendulum_swing_up"):
        make_problem("cart_pole")


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(PAPER_FINAL_TIME))
def test_paper_reference_reaches_the_goal_equilibrium(name):
    reference = paper_reference(name)
    problem = make_problem(name)
    np.testing.assert_allclose(reference.x_final, problem.goal_state, atol=1e-6)
    assert np.max(np.abs(reference.u_final)) <= 1e-8
    assert reference.method == "collocation" and reference.solver == "snopt"
    assert reference.quality in ("solved", "acceptable")
    assert reference.replay_final_error < 0.2


@pytest.mark.slow
def test_paper_reference_is_the_best_start_and_deterministic():
    reference = paper_reference("pendulum_swing_up")
    again = paper_reference("pendulum_swing_up")
    np.testing.assert_array_equal(reference.states, again.states)
    problem = dataclasses.replace(make_problem("pendulum_swing_up"), final_input=np.zeros(1))
    single = solve_trajectory(problem, CollocationOptions())
    assert reference.cost <= single.cost + 1e-9
    assert REFERENCE_STARTS.starts > 1


def test_the_cart_pole_sdf_swing_up_keeps_the_track_and_its_reference_force():
    plant = cart_pole_sdf()
    fixed, free = cart_pole_sdf_swing_up(plant, False), cart_pole_sdf_swing_up(plant, True)
    assert fixed.final_time == CART_POLE_SDF_FINAL_TIME and free.final_time is None
    limit = CART_POLE_SDF_REFERENCE_FORCE_LIMIT
    assert fixed.input_box.upper[0] == limit < plant.input_box.upper[0]
    assert fixed.state_box.upper[0] == CART_POLE_SDF_TRACK_HALF_LENGTH
    track = cart_pole_track_constraint()
    inside, outside = track.function([1.0, 0, 0, 0], [0.0]), track.function([2.0, 0, 0, 0], [0.0])
    assert inside[0] > 0 > outside[0]
