"""The MPC closed loop in the Monte-Carlo runner: disturbed runs from several initial states,
reproducible by seed, every logged input inside the box, the solve log read per sample."""

import numpy as np
import pytest

from diagrams.disturbance import BoundedDisturbance
from diagrams.monte_carlo import MonteCarloOptions, MonteCarloSamples, run_monte_carlo
from diagrams.mpc_loop import MpcClosedLoopFactory, solve_log_summary
from diagrams.tracking_judge import TrackingJudge
from systems.errors import IdentityMismatchError
from systems.executors import InProcessExecutor
from systems.lqr import TwoStageTrackerOptions, design_two_stage_tracker
from systems.mpc import MpcOptions, design_mpc
from systems.plants import Pendulum, PendulumParameters
from tests.lqr.conftest import collocated_swing_up

LIMIT = 3.0  # binds on this swing-up (its peak input is about 3.8 N m)
DT = 0.04


@pytest.fixture(scope="module")
def setup():
    plant = Pendulum(input_limit=LIMIT)
    reference = collocated_swing_up(Pendulum())
    tracker = design_two_stage_tracker(plant, reference, TwoStageTrackerOptions(
        Q=np.diag([10.0, 1.0]), R=np.array([[20.0]])))
    return plant, tracker, design_mpc(plant, tracker, MpcOptions(DT, 10))


def _run(plant, tracker, design, seeds, keep=0):
    rng = np.random.default_rng(0)
    states = tracker.x_ref.value(tracker.t0).reshape(-1) + rng.uniform(-0.2, 0.2, (2, 2))
    samples = MonteCarloSamples(states, np.zeros(2), np.full(2, tracker.t_f + 0.5), seeds)
    factory = MpcClosedLoopFactory(plant, design, BoundedDisturbance(np.array([0.0, 0.5]), 0.1,
                                                                     "uniform"))
    judge = TrackingJudge.for_tracker(tracker, tolerance=0.1)
    return run_monte_carlo(factory, judge, samples, MonteCarloOptions(
        workers=1, max_step_size=0.01, keep_trajectories=keep), executor=InProcessExecutor())


def test_disturbed_runs_reproducible_inputs_in_the_box(setup):
    plant, tracker, design = setup
    first = _run(plant, tracker, design, np.array([1, 2]), keep=2)
    again = _run(plant, tracker, design, np.array([1, 2]))
    other = _run(plant, tracker, design, np.array([4, 5]))
    np.testing.assert_array_equal(first.final_states, again.final_states)
    assert not np.array_equal(first.final_states, other.final_states)
    assert first.success_rate == 1.0
    assert np.all(first.metric("fraction_over_bound") == 0.0)
    assert np.all(first.metric("max_abs_input") <= LIMIT)
    for record in first.trajectories:
        u = record.signals["input"].values
        assert np.all(np.abs(u) <= LIMIT)
        summary = solve_log_summary(record)
        assert summary["failures"] == 0 and summary["steps"] == int((tracker.t_f + 0.5) / DT) + 1
        assert 0 < summary["solve_median_s"] <= summary["solve_max_s"]


def test_factory_refuses_another_plant(setup):
    _, _, design = setup
    with pytest.raises(IdentityMismatchError):
        MpcClosedLoopFactory(Pendulum(PendulumParameters(mass=2.0), input_limit=LIMIT), design)
