"""The MPC LeafSystem in a closed loop: every applied input in the box (every logged step), a
failed solve counted and replaced by the two-stage law, the swing-up tracked like the tracker
does, the design refusing bad input."""

import dataclasses

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from diagrams.closed_loop import assemble_closed_loop, build_tracking_closed_loop
from systems.errors import IdentityMismatchError, ParameterError, ParameterTypeError
from systems.mpc import LOG_FIELDS, MpcController, MpcOptions, design_mpc
from systems.plants import Pendulum, PendulumParameters
from tests.mpc.conftest import TIGHT_INPUT

FIELD = {name: i for i, name in enumerate(LOG_FIELDS)}


def simulate(plant, controller, x0, end):
    loop = assemble_closed_loop(plant, controller, None, logged_controller_outputs=("solve_log",))
    simulator = Simulator(loop.diagram)
    context = simulator.get_mutable_context()
    loop.set_state(context, x0)
    simulator.Initialize()
    simulator.AdvanceTo(end)
    inputs = loop.input_logger.FindLog(context)
    log = loop.extra_loggers["solve_log"].FindLog(context)
    states = loop.state_logger.FindLog(context)
    return states, inputs, log, loop.get_state(context)


def test_inputs_in_the_box_at_every_step_and_the_goal_reached(tight_pendulum, tight_tracker):
    design = design_mpc(tight_pendulum, tight_tracker, MpcOptions(0.02, 20))
    end = tight_tracker.t_f + 1.5
    states, inputs, log, final = simulate(tight_pendulum, MpcController(design), [-0.3, 0.5],
                                          end)
    u = inputs.data()
    assert u.shape[1] > 200
    assert np.all(u >= -TIGHT_INPUT) and np.all(u <= TIGHT_INPUT)
    assert np.count_nonzero(np.abs(u) > TIGHT_INPUT - 1e-4) > 10  # the bound binds
    last = log.data()[:, -1]
    assert last[FIELD["failures"]] == 0
    assert last[FIELD["steps"]] == int(round(end / 0.02)) + 1  # one solve per sample
    np.testing.assert_allclose(final, [np.pi, 0.0], atol=2e-3)


def test_closed_loop_tends_to_the_two_stage_closed_loop(wide_pendulum, wide_tracker):
    """Inputs never bind: the sampled MPC loop's state approaches the continuous tracker's as
    dt shrinks (an independent simulation of the two-stage closed loop)."""
    x0, end = np.array([0.2, -0.3]), 1.6
    loop = build_tracking_closed_loop(wide_pendulum, wide_tracker, log_tracking_error=False)
    simulator = Simulator(loop.diagram)
    context = simulator.get_mutable_context()
    loop.set_state(context, x0)
    simulator.Initialize()
    simulator.AdvanceTo(end)
    tracker_final = loop.get_state(context)
    gaps = []
    for dt in (0.04, 0.01):
        design = design_mpc(wide_pendulum, wide_tracker, MpcOptions(dt, int(round(0.2 / dt))))
        gaps.append(np.linalg.norm(simulate(wide_pendulum, MpcController(design), x0, end)[3]
                                   - tracker_final))
    assert gaps[1] < 0.35 * gaps[0]  # first order in dt: a quarter of the gap
    assert gaps[1] < 0.03


def test_a_failed_solve_is_counted_and_falls_back_to_the_two_stage_law(paper_pendulum,
                                                                       paper_tracker):
    design = design_mpc(paper_pendulum, paper_tracker, MpcOptions(0.05, 10, max_iterations=1))
    states, inputs, log, _ = simulate(paper_pendulum, MpcController(design), [0.1, 0.0], 1.01)
    data = log.data()
    assert data[FIELD["failures"], -1] == data[FIELD["steps"], -1] == 21
    assert np.all(data[FIELD["failed"]] == 1.0)
    # At each sample the held input is the saturated tracker law at the sampled state.
    for k in range(20):
        t = 0.05 * k
        at = np.flatnonzero(np.isclose(inputs.sample_times(), t + 0.025, atol=0.02))
        x = states.data()[:, np.argmin(np.abs(states.sample_times() - t))]
        expected = paper_tracker.control(t, x)  # saturated: the tracker's default
        np.testing.assert_allclose(inputs.data()[0, at], expected[0], atol=1e-9)


def test_design_refuses_bad_input(paper_pendulum, paper_tracker):
    heavy = Pendulum(PendulumParameters(mass=2.0))
    with pytest.raises(IdentityMismatchError):
        design_mpc(heavy, paper_tracker, MpcOptions(0.02))
    with pytest.raises(ParameterError, match="horizon"):
        MpcOptions(0.02, horizon=0)
    with pytest.raises(ParameterError, match="solver"):
        MpcOptions(0.02, solver="qpoases")
    with pytest.raises(ParameterTypeError):
        MpcOptions("0.02")
    with pytest.raises(ParameterError, match="slack"):
        MpcOptions(0.02, slack_linear_weight=0.0, slack_quadratic_weight=0.0)
    design = design_mpc(paper_pendulum, paper_tracker, MpcOptions(0.02))
    with pytest.raises(IdentityMismatchError):
        MpcController(design, plant=heavy)
    assert dataclasses.replace(design.options, horizon=3).horizon == 3
