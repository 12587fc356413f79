"""The comparison's MPC and noisy loops: the reference from the tube's first node, the MPC on
the case's tube, and the three noisy loops (LQR on x, on raw y, LQG) on the same seeds."""

import numpy as np
import pytest

from diagrams.disturbance import BoundedDisturbance
from diagrams.lqg_loop import LqgClosedLoopFactory, lqg_nees_band
from diagrams.monte_carlo import MonteCarloOptions, MonteCarloSamples, run_monte_carlo
from diagrams.mpc_loop import MpcClosedLoopFactory
from studies.compare.cases import CART_POLE, comparison_case
from studies.compare.judge import SOLVE_METRICS, SolvingTubeJudge
from studies.compare.lqr import design_lqr
from studies.compare.mpc import MPC_CASES, design_case_mpc
from studies.compare.output_feedback import (
    NOISY_CASES,
    band_times,
    design_case_lqg,
    inside_band,
    rms_estimation_error,
    run_noisy,
    sliced_reference,
)
from studies.compare.runs import factory, initial_states, judge_of, simulation_options
from systems.abcd.catalog import CART_POLE_ETA, CART_POLE_TUBE_SIZES
from systems.executors import InProcessExecutor
from systems.plants import Pendulum
from systems.plants.cart_pole import cart_pole_sdf
from systems.trajopt.catalog import cart_pole_sdf_reference
from tests.lqr.conftest import collocated_swing_up


def test_the_sliced_reference_is_the_same_trajectory_on_run_time():
    reference = collocated_swing_up(Pendulum())
    t_start = 0.37 * reference.t_f  # between two knots
    sliced = sliced_reference(reference, t_start)
    assert sliced.t0 == 0.0 and sliced.t_f == pytest.approx(reference.t_f - t_start)
    for s in np.linspace(0.0, sliced.t_f, 23):
        np.testing.assert_allclose(sliced.x(s), reference.x(s + t_start), atol=1e-12)
        np.testing.assert_allclose(sliced.u(s), reference.u(s + t_start), atol=1e-12)


@pytest.fixture(scope="module")
def pendulum_case():
    return comparison_case("pendulum_w", quick=True)


@pytest.mark.slow
def test_the_mpc_runs_on_the_cases_tube_with_its_solve_log(pendulum_case):
    case = pendulum_case
    tracker = design_lqr(case, case.lqr_variants[0]).tracker
    record, design = design_case_mpc(case, tracker, case.lqr_variants[0].name)
    assert design.sample_period == case.tau and design.horizon == MPC_CASES[case.name]
    np.testing.assert_array_equal(design.deviation_bound, case.tube.delta)
    source = BoundedDisturbance(case.disturbance_bound, case.tau, "vertex")
    assert isinstance(factory(case, design, source), MpcClosedLoopFactory)
    judge = judge_of(case, design)
    assert isinstance(judge, SolvingTubeJudge) and judge.metric_names[-2:] == SOLVE_METRICS
    states = initial_states(case, 3, np.random.default_rng(1))
    samples = MonteCarloSamples(states, np.zeros(3), np.full(3, case.window + case.tau),
                                np.arange(3))
    mc = run_monte_carlo(factory(case, design, source), judge, samples,
                         MonteCarloOptions(max_step_size=case.tau / 10),
                         executor=InProcessExecutor())
    assert np.all(mc.metric("failed_solves") == 0)
    assert np.all(mc.metric("max_abs_input") <= case.plant.input_box.upper[0])
    assert np.all(mc.metric("solve_median_s") > 0)
    assert mc.success_rate == 1.0  # the tube held under vertex w from these states
    assert record["controller"] == "mpc" and record["stored_bytes"] > 0


@pytest.mark.slow
def test_the_noisy_loops_share_seeds_and_the_filter_estimates_better_than_raw_measurements(
        pendulum_case):
    case = pendulum_case
    lqg = design_case_lqg(case)
    assert lqg.kalman.t0 == 0.0  # designed from the tube's first node on
    states = initial_states(case, 4, np.random.default_rng(2))
    end = case.window + case.tau
    runs = run_noisy(case, lqg, states, end, np.random.default_rng(3), 4,
                     executor=InProcessExecutor())
    again = run_noisy(case, lqg, states, end, np.random.default_rng(3), 0,
                      executor=InProcessExecutor())
    for name in runs:
        np.testing.assert_array_equal(runs[name].final_states, again[name].final_states)
    raw = rms_estimation_error(case, runs["lqr_raw"], end)
    kalman = rms_estimation_error(case, runs["lqg"], end)
    assert 0 < kalman < raw  # the filter reconstructs the velocity the angle does not give
    assert inside_band(case, lqg, runs["lqg"], end) >= 0.95


@pytest.mark.slow
def test_the_raw_baseline_measures_what_it_measures_and_takes_the_reference_for_the_rest(
        pendulum_case):
    case = pendulum_case
    lqg = design_case_lqg(case)
    states = initial_states(case, 1, np.random.default_rng(4))
    samples = MonteCarloSamples(states, np.zeros(1), np.full(1, case.window), np.array([9]))
    mc = run_monte_carlo(LqgClosedLoopFactory(case.plant, lqg, "raw"), case.judge(), samples,
                         MonteCarloOptions(keep_trajectories=1), executor=InProcessExecutor())
    record = mc.trajectories[0]
    x, raw = record.signals["state"], record.signals["estimate"]
    reference = np.array([lqg.tracker.x_ref.value(t).reshape(-1) for t in raw.times]).T
    np.testing.assert_allclose(raw.values[1], reference[1], atol=1e-12)  # the velocity: x_ref
    noise = raw.values[0] - x.values[0]  # the angle as measured: x + v, v of its PSD
    assert 0 < np.std(noise) < 5 * np.sqrt(lqg.measurement.V[0, 0] / lqg.measurement.noise_interval)


@pytest.mark.slow
def test_the_cart_pole_filter_is_consistent_in_the_full_tube():
    """The full run's cart-pole case (cart_pole.sdf, its full tube: P0 = diag(delta^2 / 3),
    V = 1e-6) on the quick swing-up: the NEES of 12 runs from the study's initial states under
    the study's noise stays in its chi-square band. (The gain's spline once overshot to
    gains of the wrong sign in the first milliseconds, where P falls fast: 3 % inside.)"""
    quick = CART_POLE_TUBE_SIZES[True]
    reference = cart_pole_sdf_reference(cart_pole_sdf(), quick.reference_starts,
                                        quick.reference_workers).best
    case = comparison_case(CART_POLE, quick=False, reference=reference)
    assert CART_POLE in NOISY_CASES
    np.testing.assert_allclose(case.tube.delta,
                               CART_POLE_TUBE_SIZES[False].radius_cells * CART_POLE_ETA)
    lqg = design_case_lqg(case)
    count, end = 12, case.window + case.tau
    states = initial_states(case, count, np.random.default_rng(5))
    samples = MonteCarloSamples(states, np.zeros(count), np.full(count, end),
                                np.random.default_rng(7).integers(0, 2**62, size=count))
    mc = run_monte_carlo(LqgClosedLoopFactory(case.plant, lqg), case.judge(), samples,
                         simulation_options(case, count, count), executor=InProcessExecutor())
    assert mc.num_errors == 0
    band = lqg_nees_band(mc.trajectories, lqg, band_times(case, end))
    assert band.fraction_inside >= 0.8, (band.lower, band.upper, band.average)
    assert inside_band(case, lqg, mc, end) >= 0.97
