"""The Monte-Carlo runner: reproducible over workers, chunks and start methods; honest metrics."""

import dataclasses
import logging
import os

import numpy as np
import pytest
from pydrake.systems.primitives import MatrixGain

from diagrams.closed_loop import TrackingClosedLoopFactory, assemble_closed_loop
from diagrams.initial_states import offsets_in_region, samples_around_reference
from diagrams.monte_carlo import (
    MonteCarloOptions,
    MonteCarloSamples,
    run_monte_carlo,
    simulate_chunk,
)
from diagrams.tracking_judge import TrackingJudge
from systems.box import Box
from systems.errors import DimensionError, ParameterError
from systems.lqr.piecewise import scaled
from systems.lqr.tracker import TwoStageTrackerOptions, design_two_stage_tracker
from systems.plants import Pendulum, PendulumParameters, Plant
from systems.trajopt.catalog import paper_reference

pytestmark = pytest.mark.timeout(300)  # a hang guard: a regression fails, CI does not stall

Q = np.diag([10.0, 1.0])
R = np.array([[20.0]])
SUCCESS_TOLERANCE = 1e-2  # |x(t_f + settle) - x_f|_2
SETTLE_S = 1.0
PENDULUM = Pendulum(PendulumParameters(), 5.0)


@pytest.fixture(scope="module")
def reference():
    return paper_reference("pendulum_swing_up")


def _design(reference, Q_weight, saturate=True, R_weight=R):
    options = TwoStageTrackerOptions(Q=Q_weight, R=R_weight, goal_input=[0.0],
                                     saturate=saturate)
    return design_two_stage_tracker(PENDULUM, reference, options)


@pytest.fixture(scope="module")
def factory(reference):
    return TrackingClosedLoopFactory(plant=PENDULUM, tracker=_design(reference, Q))


@pytest.fixture(scope="module")
def judge(factory):
    return TrackingJudge.for_tracker(factory.tracker, SUCCESS_TOLERANCE)


def _samples(reference, count, radius=0.5, seed=7, random_start_time=False):
    return samples_around_reference(reference, radius, count, np.random.default_rng(seed),
                                    end_time=reference.t_f + SETTLE_S,
                                    random_start_time=random_start_time)


@pytest.mark.slow
def test_identical_results_for_one_and_two_workers(reference, factory, judge):
    samples = _samples(reference, 24, random_start_time=True)
    one = run_monte_carlo(factory, judge, samples, MonteCarloOptions(workers=1, chunk_size=5,
                                                                     keep_trajectories=3))
    two = run_monte_carlo(factory, judge, samples, MonteCarloOptions(workers=2, chunk_size=7,
                                                                     keep_trajectories=3))
    np.testing.assert_array_equal(one.metrics, two.metrics)
    np.testing.assert_array_equal(one.final_states, two.final_states)
    np.testing.assert_array_equal(one.success, two.success)
    assert [r.index for r in two.trajectories] == [0, 1, 2]
    for a, b in zip(one.trajectories, two.trajectories, strict=True):
        np.testing.assert_array_equal(a.signals["state"].values, b.signals["state"].values)
    assert one.success_rate == two.success_rate > 0.5


def test_deviation_from_states_equals_the_logged_tracking_error(reference, factory, judge):
    samples = _samples(reference, 4, random_start_time=True)
    logged = dataclasses.replace(factory, log_tracking_error=True, log_input=False)
    from_error = run_monte_carlo(logged, judge, samples, MonteCarloOptions())
    from_states = run_monte_carlo(factory, judge, samples, MonteCarloOptions())
    np.testing.assert_allclose(from_error.metric("max_deviation"),
                               from_states.metric("max_deviation"), rtol=1e-12)
    assert np.all(np.isnan(from_error.metric("max_abs_input")))
    assert np.all(from_states.metric("max_abs_input") > 0)


def test_the_unit_of_work_equals_the_runner(reference, factory, judge):
    samples = _samples(reference, 6)
    options = MonteCarloOptions()
    chunk = simulate_chunk(factory, judge, samples.take(2, 6), options, first_index=2)
    full = run_monte_carlo(factory, judge, samples, options)
    np.testing.assert_array_equal(chunk.metrics, full.metrics[2:])


def test_same_seed_same_samples_and_progress_reaches_the_total(reference, factory, judge):
    a, b = _samples(reference, 10), _samples(reference, 10)
    np.testing.assert_array_equal(a.initial_states, b.initial_states)
    np.testing.assert_array_equal(a.seeds, b.seeds)
    calls = []
    run_monte_carlo(factory, judge, a, MonteCarloOptions(chunk_size=4),
                    progress=lambda label, done, total: calls.append((done, total)))
    assert calls[0] == (0, 10) and calls[-1] == (10, 10) and len(calls) == 4


def test_success_metric_fails_a_bad_tracker_from_a_far_start(reference, judge):
    # A tiny Q alone does not make LQR bad here: as Q -> 0 the gain tends to the
    # minimum-energy stabilizing one (mirrored poles), which still converges (measured:
    # Q = 1e-4 I succeeds from radius 1.5). So the tiny-Q design's gains are also cut
    # 1000-fold, below what holds the pendulum upright.
    tiny = _design(reference, 1e-4 * np.eye(2))
    weak = dataclasses.replace(tiny, K=scaled(tiny.K, 1e-3), K_stage1=1e-3 * tiny.K_stage1)
    bad = TrackingClosedLoopFactory(plant=PENDULUM, tracker=weak)
    samples = _samples(reference, 8, radius=1.5, seed=3)
    result = run_monte_carlo(bad, judge, samples, MonteCarloOptions())
    assert result.success_rate < 0.5
    assert np.all(result.metric("final_error")[~result.success] > SUCCESS_TOLERANCE)
    good = run_monte_carlo(TrackingClosedLoopFactory(PENDULUM, tiny), judge, samples,
                           MonteCarloOptions())
    assert good.success_rate == 1.0


def _sqrt_decay() -> Plant:
    return Plant("sqrt_decay", lambda x, u: [-np.sqrt(x[0]) + u[0]], ("x",), ("u",),
                 Box([-np.inf], [np.inf]))


@dataclasses.dataclass(frozen=True)
class _LeavingTheDomainFactory:
    """x' = -sqrt(x) - x reaches x < 0, where sqrt raises inside the simulator."""

    def build(self):
        return assemble_closed_loop(_sqrt_decay(), MatrixGain(np.array([[-1.0]])))


def test_a_run_that_raises_is_a_recorded_error():
    samples = MonteCarloSamples(np.array([[1.0], [4.0]]), [0.0, 0.0], [5.0, 5.0], [0, 0])
    judge = TrackingJudge(goal_state=np.zeros(1), tolerance=SUCCESS_TOLERANCE)
    result = run_monte_carlo(_LeavingTheDomainFactory(), judge, samples, MonteCarloOptions())
    assert not result.success.any() and result.verdicts.tolist() == ["error", "error"]
    assert all("out of domain" in failure for failure in result.failures)
    assert [e.index for e in result.errors] == [0, 1]
    assert {e.stage for e in result.errors} == {"simulate"}
    assert result.error_rate == 1.0


def test_initial_states_lie_in_their_region():
    rng = np.random.default_rng(0)
    box = offsets_in_region(rng, 500, 3, 0.3, "box")
    ball = offsets_in_region(rng, 500, 3, 0.3, "ball")
    assert np.all(np.abs(box) <= 0.3) and np.max(np.abs(box)) > 0.29
    norms = np.linalg.norm(ball, axis=1)
    assert np.all(norms <= 0.3) and np.max(norms) > 0.29
    with pytest.raises(ParameterError, match="region"):
        offsets_in_region(rng, 5, 3, 0.3, "sphere")


def test_random_start_times_lie_on_the_reference(reference):
    samples = _samples(reference, 50, radius=0.0, random_start_time=True)
    assert np.all((samples.start_times >= reference.t0) & (samples.start_times <= reference.t_f))
    np.testing.assert_allclose(samples.initial_states, reference.x(samples.start_times).T)


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:This process .* is multi-threaded:DeprecationWarning")
def test_results_are_bit_identical_for_every_start_method_and_chunk_size(reference, factory,
                                                                         judge):
    samples = _samples(reference, 12, random_start_time=True)
    base = run_monte_carlo(factory, judge, samples, MonteCarloOptions(workers=1, chunk_size=12))
    for method, chunk in (("fork", 1), ("forkserver", 5), ("spawn", 7)):
        other = run_monte_carlo(factory, judge, samples,
                                MonteCarloOptions(workers=2, chunk_size=chunk,
                                                  start_method=method))
        assert other.backend == f"process pool ({method})"
        np.testing.assert_array_equal(other.metrics, base.metrics)
        np.testing.assert_array_equal(other.final_states, base.final_states)
        assert other.verdicts.tolist() == base.verdicts.tolist()


def test_zero_samples_raise_instead_of_a_nan_success_rate(factory, judge):
    empty = MonteCarloSamples(np.zeros((0, 2)), np.zeros(0), np.zeros(0), np.zeros(0, int))
    with pytest.raises(ParameterError, match="samples is empty"):
        run_monte_carlo(factory, judge, empty, MonteCarloOptions())


def test_more_workers_than_cpus_are_clamped_with_a_log_line(reference, factory, judge, caplog):
    samples = _samples(reference, 4 * (os.cpu_count() or 1) + 4)
    with caplog.at_level(logging.WARNING, logger="diagrams.monte_carlo"):
        result = run_monte_carlo(factory, judge, samples,
                                 MonteCarloOptions(workers=64, chunk_size=1))
    assert result.workers == os.cpu_count()
    assert "workers = 64 exceeds" in caplog.text


def test_states_of_the_wrong_size_and_bad_arguments_raise(reference, factory, judge):
    three = MonteCarloSamples(np.zeros((2, 3)), np.zeros(2), np.ones(2), np.zeros(2, int))
    with pytest.raises(DimensionError, match="3 components; the closed loop's plant has 2"):
        run_monte_carlo(factory, judge, three, MonteCarloOptions())
    samples = _samples(reference, 2)
    with pytest.raises(ParameterError, match="judge"):
        run_monte_carlo(factory, lambda record: None, samples, MonteCarloOptions())
    with pytest.raises(ParameterError, match="options"):
        run_monte_carlo(factory, judge, samples, {"workers": 2})


@pytest.mark.filterwarnings("ignore:This process .* is multi-threaded:DeprecationWarning")
def test_an_unpicklable_judge_is_refused_by_default_and_fine_under_an_explicit_fork(reference,
                                                                                    factory):
    samples = _samples(reference, 4)
    inner = TrackingJudge.for_tracker(factory.tracker, SUCCESS_TOLERANCE)
    judge = dataclasses.replace(inner)
    object.__setattr__(judge, "note", lambda: "closures do not pickle")
    for method in ("spawn", None):  # None: the default, "forkserver"
        options = MonteCarloOptions(workers=2, chunk_size=2, **(
            {"start_method": method} if method else {}))
        with pytest.raises(ParameterError, match=f"judge .* cannot be pickled.*start_method "
                                                 f"'{options.start_method}'.*'fork'"):
            run_monte_carlo(factory, judge, samples, options)
    forked = run_monte_carlo(factory, judge, samples, MonteCarloOptions(workers=2, chunk_size=2,
                                                                        start_method="fork"))
    assert forked.success_rate == 1.0


def test_unsaturated_runs_report_how_often_and_how_far_the_input_left_its_box(reference):
    # high gains (Q = diag(100, 10), R = 1) from a box of 1: some runs need |u| > 5
    stiff = _design(reference, np.diag([100.0, 10.0]), saturate=False, R_weight=np.eye(1))
    free = TrackingClosedLoopFactory(PENDULUM, stiff)
    judge = TrackingJudge.for_tracker(free.tracker, SUCCESS_TOLERANCE)
    samples = _samples(reference, 12, radius=1.0, seed=5)
    result = run_monte_carlo(free, judge, samples, MonteCarloOptions(workers=2, chunk_size=4))
    summary = result.input_bound_summary()
    max_input = result.metric("max_abs_input")
    over = max_input > PENDULUM.input_box.upper[0]
    assert summary.runs == 12 and summary.runs_over_bound == int(np.count_nonzero(over)) > 0
    assert summary.max_excess == pytest.approx(np.max(max_input) - 5.0, rel=1e-12)
    assert 0.0 < summary.mean_fraction_of_steps < 1.0
    assert "input outside the plant's box in" in summary.describe()
    saturated = TrackingClosedLoopFactory(PENDULUM, free.tracker.with_saturation(True))
    clipped = run_monte_carlo(saturated, judge, samples, MonteCarloOptions(workers=2))
    assert clipped.input_bound_summary().runs_over_bound == 0
    assert np.max(clipped.metric("max_abs_input")) <= 5.0
