"""The funnel along the pendulum's swing-up against Drake simulations of the saturated
tracker and against the sampled region-of-attraction estimate."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from diagrams.closed_loop import TrackingClosedLoopFactory, build_tracking_closed_loop
from diagrams.monte_carlo import MonteCarloOptions
from diagrams.region_of_attraction import RegionOfAttractionOptions, estimate_radii
from diagrams.tracking_judge import TrackingJudge
from systems.certificates import (
    CertificateOptions,
    certify_funnel,
    certify_goal_region,
    certify_stage1_region,
)
from systems.certificates.sampled_check import ellipsoid_points
from systems.errors import ParameterError
from systems.lqr import TwoStageTrackerOptions, design_two_stage_tracker
from systems.plants import Pendulum
from systems.trajopt.catalog import paper_reference

INSIDE = 1e-6  # relative slack of "inside a level set" (the integrator's accuracy)


@pytest.fixture(scope="module")
def design():
    plant = Pendulum(input_limit=5.0)
    reference = paper_reference("pendulum_swing_up")
    tracker = design_two_stage_tracker(plant, reference, TwoStageTrackerOptions(
        Q=np.diag([10.0, 1.0]), R=np.array([[20.0]]), saturate=True))
    goal = certify_goal_region(plant, tracker)
    funnel = certify_funnel(plant, tracker, goal, CertificateOptions(knots=16))
    return plant, reference, tracker, goal, funnel


@pytest.mark.slow
def test_every_simulated_run_from_the_entrance_stays_in_the_funnel(design):
    plant, _, tracker, goal, funnel = design
    assert goal.certified and funnel.certified
    assert funnel.gram_margin > 0 and funnel.between_margin < 0
    assert funnel.between_knots == "sampled"  # proved at the knots, sampled between them
    assert np.all(funnel.rho > 0) and funnel.rho[-1] <= goal.rho
    loop = build_tracking_closed_loop(plant, tracker, log_input=False, log_tracking_error=False)
    simulator = Simulator(loop.diagram)
    context = simulator.get_mutable_context()
    plant_context = loop.diagram.GetMutableSubsystemContext(loop.plant, context)
    rng = np.random.default_rng(11)
    starts = funnel.x_ref[0] + np.concatenate(
        [ellipsoid_points(rng, funnel.S[0], funnel.rho[0], 200, b) for b in (False, True)])
    worst_funnel, worst_goal, worst_final = 0.0, 0.0, 0.0
    for x0 in starts:
        context.SetTime(tracker.t0)
        plant_context.SetContinuousState(x0)
        simulator.Initialize()
        for k, t in enumerate(funnel.times[1:], start=1):
            simulator.AdvanceTo(t)
            d = plant_context.get_continuous_state_vector().CopyToVector() - funnel.x_ref[k]
            worst_funnel = max(worst_funnel, float(d @ funnel.S[k] @ d) / funnel.rho[k])
        worst_goal = max(worst_goal, float(d @ goal.S @ d) / goal.rho)
        simulator.AdvanceTo(tracker.t_f + 6.0)
        d = plant_context.get_continuous_state_vector().CopyToVector() - goal.x_f
        worst_final = max(worst_final, float(d @ goal.S @ d) / goal.rho)
    assert worst_funnel <= 1.0 + INSIDE  # inside the funnel at every knot
    assert worst_goal <= 1.0 + INSIDE  # in the certified goal region at t_f
    assert worst_final < 1e-3  # and converged


@pytest.mark.slow
def test_certified_entrance_lies_inside_the_sampled_estimate(design):
    plant, reference, tracker, _, funnel = design
    estimate = estimate_radii(
        TrackingClosedLoopFactory(plant=plant, tracker=tracker),
        TrackingJudge.for_tracker(tracker, tolerance=1e-2), reference, [reference.t0],
        np.random.default_rng(3),
        RegionOfAttractionOptions(samples_per_trial=40, radius_upper=2.0, bisection_steps=6),
        MonteCarloOptions(workers=1))
    assert funnel.entrance_radius <= estimate.radii[0]


@pytest.mark.slow
def test_funnel_refuses_a_goal_that_is_not_certified(design):
    plant, _, tracker, goal, _ = design
    other = certify_stage1_region(plant, goal.x_f + 0.0, tracker.u_f, tracker.K_stage1,
                                  tracker.S_stage1, [-5.0], [5.0])
    uncertified = type(other)(**{**other.__dict__, "certified": False, "rho": 0.0})
    with pytest.raises(ParameterError, match="certified stage-1 region"):
        certify_funnel(plant, tracker, uncertified)
