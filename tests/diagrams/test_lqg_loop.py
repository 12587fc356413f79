"""The noisy LQG closed loop: the filter is consistent (NEES in its chi-square band over seeded
Monte-Carlo runs) on the pendulum and the cart-pole, separation holds on a linear plant, runs
are reproducible from their seeds."""

import numpy as np
import pytest
from pydrake.common import RandomGenerator

from diagrams.lqg_loop import (
    LqgClosedLoopFactory,
    LqgJudge,
    build_lqg_closed_loop,
    estimation_errors,
    lqg_nees_band,
    lqg_samples,
    run_lqg_monte_carlo,
)
from diagrams.monte_carlo import MonteCarloOptions, Verdict, run_monte_carlo
from diagrams.tracking_judge import TrackingJudge
from systems.estimation import (
    KalmanFilterOptions,
    MeasurementModel,
    ProcessNoise,
    design_kalman_filter,
    design_lqg_tracker,
    lqg_from_tracker,
    measure_states,
    stationary_costs,
)
from systems.executors import InProcessExecutor
from systems.lqr import TwoStageTrackerOptions
from systems.plants import Pendulum
from systems.plants.catalog import make_plant
from systems.trajopt.catalog import cartpole_swing_up, pendulum_swing_up
from tests.estimation.cases import constant_reference, double_integrator, swing_up

DELTA = 0.01
"""Hold interval of the simulated white noise in these tests (s)."""


@pytest.fixture(scope="module")
def pendulum_case():
    plant = Pendulum()
    return plant, swing_up(pendulum_swing_up())


def _pendulum_lqg(plant, reference, sample_period=None):
    V = 1e-4 if sample_period is None else 1e-3
    return design_lqg_tracker(
        plant, reference, TwoStageTrackerOptions(np.diag([10.0, 1.0]), [[1.0]]),
        measure_states(plant, ("theta",), V, sample_period, DELTA),
        ProcessNoise(np.diag([0.0, 0.05]), DELTA), KalmanFilterOptions(np.diag([0.01, 0.04])))


def _runs(plant, lqg, count, end_time, estimator="kalman", seed=5):
    samples = lqg_samples(lqg, count, np.random.default_rng(seed), end_time)
    judge = LqgJudge(TrackingJudge.for_tracker(lqg.tracker, 0.2), lqg)
    return run_monte_carlo(LqgClosedLoopFactory(plant, lqg, estimator), judge, samples,
                           MonteCarloOptions(keep_trajectories=count),
                           executor=InProcessExecutor())


def _assert_consistent(lqg, result, end_time):
    assert not result.errors
    times = np.linspace(0.05, end_time, 30)
    band = lqg_nees_band(result.trajectories, lqg, times)
    assert band.fraction_inside >= 0.8, (band.lower, band.upper, band.average)
    # The test can fail: the same errors against a covariance a third too small leave the band.
    overconfident = lqg_nees_band(result.trajectories, lqg, times)
    errors = estimation_errors(result.trajectories, times)
    covariances = np.array([lqg.kalman.covariance(t) for t in times])
    eps = np.einsum("rik,kij,rjk->k", errors, np.linalg.inv(covariances / 3.0), errors)
    assert np.mean((eps / errors.shape[0] >= overconfident.lower)
                   & (eps / errors.shape[0] <= overconfident.upper)) <= 0.2
    # The figure's band: about 99.7 % of the error samples inside +-3 sigma.
    inside = np.abs(errors) <= lqg.kalman.three_sigma(times)[None]
    assert np.mean(inside) >= 0.97


def test_pendulum_filter_is_consistent_measuring_the_angle_only(pendulum_case):
    plant, reference = pendulum_case
    lqg = _pendulum_lqg(plant, reference)
    end_time = reference.t_f + 1.0
    result = _runs(plant, lqg, 24, end_time)
    _assert_consistent(lqg, result, end_time)
    assert np.nanmean(result.metric("mean_nees")) == pytest.approx(2.0, rel=0.3)


@pytest.mark.slow
def test_pendulum_sampled_filter_is_consistent(pendulum_case):
    plant, reference = pendulum_case
    lqg = _pendulum_lqg(plant, reference, sample_period=0.02)
    end_time = reference.t_f + 0.5
    _assert_consistent(lqg, _runs(plant, lqg, 16, end_time), end_time)


@pytest.mark.slow
def test_cart_pole_filter_is_consistent_measuring_its_two_positions():
    plant = make_plant("cartpole")
    reference = swing_up(cartpole_swing_up(num_segments=20))
    lqg = design_lqg_tracker(
        plant, reference, TwoStageTrackerOptions(np.diag([10.0, 10.0, 1.0, 1.0]), [[0.1]]),
        measure_states(plant, ("p", "theta"), 1e-4, None, DELTA),
        ProcessNoise(np.diag([0.0, 0.0, 0.02, 0.05]), DELTA),
        KalmanFilterOptions(np.diag([1e-3, 1e-3, 1e-2, 1e-2])))
    end_time = reference.t_f + 1.0
    _assert_consistent(lqg, _runs(plant, lqg, 24, end_time), end_time)


def pendulum_tip(x):
    """A camera's view of the pendulum: its tip (l sin theta, -l cos theta), l = 0.5 m."""
    return [0.5 * np.sin(x[0]), -0.5 * np.cos(x[0])]


@pytest.mark.slow
def test_pendulum_filter_is_consistent_seeing_its_tip_through_a_nonlinear_h(pendulum_case):
    plant, reference = pendulum_case
    measurement = MeasurementModel.from_function(pendulum_tip, 2, 1e-5 * np.eye(2),
                                                 noise_interval=DELTA)
    lqg = design_lqg_tracker(plant, reference,
                             TwoStageTrackerOptions(np.diag([10.0, 1.0]), [[1.0]]), measurement,
                             ProcessNoise(np.diag([0.0, 0.05]), DELTA),
                             KalmanFilterOptions(np.diag([0.01, 0.04])))
    end_time = reference.t_f + 1.0
    _assert_consistent(lqg, _runs(plant, lqg, 24, end_time), end_time)


def test_runs_are_reproducible_and_the_filter_beats_the_raw_measurement(pendulum_case):
    plant, reference = pendulum_case
    lqg = _pendulum_lqg(plant, reference)
    end_time = reference.t_f
    first, again = (_runs(plant, lqg, 3, end_time) for _ in range(2))
    np.testing.assert_array_equal(first.final_states, again.final_states)
    other = _runs(plant, lqg, 3, end_time, seed=6)
    assert not np.allclose(first.final_states, other.final_states)
    raw = _runs(plant, lqg, 3, end_time, estimator="raw")
    assert np.all(raw.metric("rms_estimation_error") > 3 * first.metric("rms_estimation_error"))
    # One seed draws the same process noise in every loop (its source is added first).
    values = []
    for estimator in ("kalman", "raw", "exact"):
        loop = build_lqg_closed_loop(plant, lqg, estimator)
        context = loop.diagram.CreateDefaultContext()
        loop.diagram.SetRandomContext(context, RandomGenerator(11))
        source = loop.diagram.GetSubsystemByName("process_noise")
        values.append(source.get_output_port(0).Eval(source.GetMyContextFromRoot(context)))
    assert np.any(values[0]) and all(np.array_equal(values[0], v) for v in values)


def test_one_call_monte_carlo_around_an_existing_tracker(pendulum_case):
    plant, reference = pendulum_case
    designed = _pendulum_lqg(plant, reference)
    lqg = lqg_from_tracker(plant, reference, designed.tracker, designed.measurement,
                           designed.process_noise, KalmanFilterOptions(np.diag([0.01, 0.04])))
    np.testing.assert_array_equal(lqg.kalman.steady_gain, designed.kalman.steady_gain)
    samples = lqg_samples(lqg, 3, np.random.default_rng(1), reference.t_f)
    times = np.linspace(0.0, reference.t_f, 25)
    outcome = run_lqg_monte_carlo(plant, lqg, samples, times=times,
                                  executor=InProcessExecutor())
    assert outcome.errors.errors.shape == (3, 2, 25)
    assert outcome.errors.three_sigma.shape == (2, 25)
    np.testing.assert_allclose(outcome.errors.three_sigma[:, 0], 3 * np.sqrt([0.01, 0.04]))
    assert outcome.nees.runs == 3 and outcome.nees.average.shape == (25,)
    assert run_lqg_monte_carlo(plant, lqg, samples, "exact",
                               executor=InProcessExecutor()).errors is None
    loop = build_lqg_closed_loop(plant, lqg, "raw", log_measurement=True)
    assert set(loop.loggers()) == {"state", "input", "estimate", "measurement"}


class _CostRate:
    """(1 / (T - T1)) int_{T1}^{T} x^T x + u^T u dt of a run (Q = I, R = 1)."""

    metric_names = ("cost_rate",)

    def __init__(self, burn_in: float):
        self.burn_in = burn_in

    def __call__(self, record):
        x, u = record.signals["state"], record.signals["input"]
        keep = x.times >= self.burn_in
        rate = np.sum(x.values[:, keep] ** 2, axis=0) + np.sum(u.values[:, keep] ** 2, axis=0)
        span = x.times[keep][-1] - x.times[keep][0]
        return Verdict(True, (float(np.trapezoid(rate, x.times[keep]) / span),))


@pytest.mark.slow
def test_separation_lqg_cost_is_lqr_cost_plus_estimation_cost_on_a_linear_plant():
    plant = double_integrator()
    reference = constant_reference(plant, 0.5)
    measurement = MeasurementModel([[1.0, 0.0]], [[0.05]], noise_interval=DELTA)
    noise = ProcessNoise(np.diag([0.0, 1.0]), DELTA)
    steady = design_kalman_filter(plant, reference, measurement, noise,
                                  KalmanFilterOptions(np.eye(2))).steady_covariance
    lqg = design_lqg_tracker(plant, reference,
                             TwoStageTrackerOptions(np.eye(2), [[1.0]], saturate=False),
                             measurement, noise, KalmanFilterOptions(steady))
    tracker, kalman = lqg.tracker, lqg.kalman
    expected = stationary_costs([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], tracker.Q, tracker.R,
                                tracker.K_stage1, tracker.S_stage1, kalman.steady_gain,
                                measurement.C, measurement.V, noise.W)
    count, end_time = 12, 10.0
    samples = lqg_samples(lqg, count, np.random.default_rng(2), end_time)
    rates = {}
    for estimator in ("exact", "kalman"):
        result = run_monte_carlo(LqgClosedLoopFactory(plant, lqg, estimator, log_estimate=False),
                                 _CostRate(2.0), samples, MonteCarloOptions(),
                                 executor=InProcessExecutor())
        rates[estimator] = result.metric("cost_rate")
    difference = rates["kalman"] - rates["exact"]  # the same process noise in both loops

    def within(values, value):
        error = values.std(ddof=1) / np.sqrt(values.size)
        return abs(values.mean() - value) <= 3.0 * error + 0.05 * value

    assert within(rates["exact"], expected["lqr"])
    assert within(rates["kalman"], expected["lqg"])
    assert within(difference, expected["estimation"])
    assert expected["estimation"] > 5 * difference.std(ddof=1) / np.sqrt(count)
