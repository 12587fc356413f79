"""Open-loop replay against a closed-form trajectory and against a deliberately wrong one."""

import numpy as np
import pytest

from systems.errors import DimensionError, IdentityMismatchError
from systems.plants import Nonlinear3D, Pendulum, PendulumParameters
from systems.trajopt import Reference, replay, solve_trajectory
from systems.trajopt.catalog import pendulum_swing_up


def _double_integrator_reference(plant, hold: str) -> Reference:
    """u = 1 on [0, 1]: x = (t^2 / 2, t) exactly, whatever the hold."""
    t = np.linspace(0.0, 1.0, 5)
    return Reference(times=t, states=np.vstack([t**2 / 2, t]),
                     state_derivatives=np.vstack([t, np.ones_like(t)]),
                     inputs=np.ones((1, t.size)), input_interpolation=hold,
                     goal=np.array([0.5, 1.0]))


@pytest.mark.parametrize("hold", ["zoh", "foh"])
def test_exact_reference_replays_exactly(hold, rest_to_rest):
    plant = rest_to_rest().plant
    result = replay(_double_integrator_reference(plant, hold), plant)
    assert result.final_error < 1e-9
    assert result.max_deviation < 1e-9


def test_held_input_jumps_are_applied_at_the_knots(rest_to_rest):
    """u = +1 then -1: x2 goes 0 -> 0.5 -> 0; foh would blur the switch."""
    plant = rest_to_rest().plant
    t = np.array([0.0, 0.5, 1.0])
    x = np.array([[0.0, 0.125, 0.25], [0.0, 0.5, 0.0]])
    xd = np.array([[0.0, 0.5, 0.0], [1.0, -1.0, -1.0]])
    left = np.array([[0.0, 0.5, 0.0], [1.0, 1.0, -1.0]])
    ref = Reference(times=t, states=x, state_derivatives=xd, inputs=np.array([[1.0, -1.0, -1.0]]),
                    input_interpolation="zoh", goal=x[:, -1], left_state_derivatives=left)
    result = replay(ref, plant)
    assert result.final_error < 1e-9 and result.max_deviation < 1e-9


def test_wrong_reference_shows_its_error(rest_to_rest):
    plant = rest_to_rest().plant
    ref = _double_integrator_reference(plant, "foh")
    ref = ref.with_diagnostics(goal=np.array([0.6, 1.0]))
    assert replay(ref, plant).final_error == pytest.approx(0.1, abs=1e-9)


def test_dimension_mismatch_raises(rest_to_rest):
    ref = _double_integrator_reference(rest_to_rest().plant, "zoh")
    with pytest.raises(DimensionError, match="nonlinear3d"):
        replay(ref, Nonlinear3D())


def test_replay_refuses_a_reference_of_another_plant():
    reference = solve_trajectory(pendulum_swing_up(num_segments=6, fixed_time=True))
    with pytest.raises(IdentityMismatchError, match="dynamics_sha256"):
        replay(reference, Pendulum(PendulumParameters(mass=2.0)))
