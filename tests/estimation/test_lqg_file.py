"""The LQG design's .npz: a round trip gives the same arrays and the same noisy closed loop; a
corrupt or mismatched file is refused with a typed error naming the field."""

import dataclasses
import json

import numpy as np
import pytest

from diagrams.lqg_loop import LqgClosedLoopFactory, LqgJudge, lqg_samples
from diagrams.monte_carlo import MonteCarloOptions, run_monte_carlo
from diagrams.tracking_judge import TrackingJudge
from systems.errors import FileFormatError, IdentityMismatchError, ParameterError
from systems.estimation import (
    KalmanFilterOptions,
    LqgTracker,
    MeasurementModel,
    ProcessNoise,
    design_lqg_tracker,
    measure_states,
)
from systems.estimation.lqg_file import KIND
from systems.executors import InProcessExecutor
from systems.fileformat import HEADER
from systems.lqr import TwoStageTracker, TwoStageTrackerOptions
from systems.plants import Pendulum, PendulumParameters
from tests import hostile_files

DELTA = 0.01
KALMAN_ARRAYS = ("initial_estimate", "P0", "x_f", "u_f", "A_f", "C_f", "steady_gain",
                 "steady_covariance", "covariance_times", "covariances", "sample_times",
                 "sample_gains")


def _design(plant, reference, sample_period=None):
    return design_lqg_tracker(
        plant, reference, TwoStageTrackerOptions(np.diag([10.0, 1.0]), [[1.0]]),
        measure_states(plant, ("theta",), 1e-4 if sample_period is None else 1e-3,
                       sample_period, DELTA),
        ProcessNoise(np.diag([0.0, 0.05]), DELTA), KalmanFilterOptions(np.diag([0.01, 0.04])))


@pytest.fixture(scope="module")
def designs(pendulum, pendulum_reference):
    """The pendulum's LQG measuring its angle: continuous, and sampled every 0.02 s."""
    return {period: _design(pendulum, pendulum_reference, period) for period in (None, 0.02)}


@pytest.fixture(scope="module", params=[None, 0.02], ids=["continuous", "sampled"])
def saved(request, designs, tmp_path_factory):
    lqg = designs[request.param]
    return lqg, lqg.save(tmp_path_factory.mktemp("lqg") / "lqg")


def _final_states(plant, lqg):
    samples = lqg_samples(lqg, 3, np.random.default_rng(4), lqg.kalman.t_f + 0.3)
    judge = LqgJudge(TrackingJudge.for_tracker(lqg.tracker, 0.2), lqg)
    result = run_monte_carlo(LqgClosedLoopFactory(plant, lqg), judge, samples,
                             MonteCarloOptions(keep_trajectories=3), executor=InProcessExecutor())
    assert not result.errors
    return [(r.signals["state"].values, r.signals["estimate"].values)
            for r in result.trajectories]


def test_a_round_trip_gives_the_same_arrays_and_the_same_closed_loop(saved, pendulum):
    lqg, path = saved
    loaded = LqgTracker.load(path, plant=pendulum)
    k, l = lqg.kalman, loaded.kalman
    for name in KALMAN_ARRAYS:
        np.testing.assert_array_equal(getattr(l, name), getattr(k, name), err_msg=name)
    assert (l.t0, l.t_f, l.sampled) == (k.t0, k.t_f, k.sampled)
    for name in ("C", "V"):
        np.testing.assert_array_equal(getattr(l.measurement, name), getattr(k.measurement, name))
    assert l.measurement.sample_period == k.measurement.sample_period
    assert l.measurement.noise_interval == k.measurement.noise_interval
    assert l.measurement.output_names == ("theta",)
    np.testing.assert_array_equal(l.process_noise.W, k.process_noise.W)
    assert l.process_noise.interval == k.process_noise.interval
    for t in np.linspace(k.t0, k.t_f + 0.5, 29):
        np.testing.assert_array_equal(l.gain(t), k.gain(t))
        np.testing.assert_array_equal(l.covariance(t), k.covariance(t))
        np.testing.assert_array_equal(loaded.tracker.K.value(min(t, k.t_f)),
                                      lqg.tracker.K.value(min(t, k.t_f)))
    assert loaded.tracker.plant_identity == pendulum.identity()
    # the same seeds give the same noisy runs, step by step
    for (x, x_hat), (y, y_hat) in zip(_final_states(pendulum, lqg),
                                      _final_states(pendulum, loaded), strict=True):
        np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(x_hat, y_hat)


def _arrays(path) -> dict:
    with np.load(path, allow_pickle=False) as data:
        return {name: data[name] for name in data.files}


def _corrupt(path, tmp_path, change) -> str:
    arrays = _arrays(path)
    change(arrays)
    target = tmp_path / "corrupt.npz"
    np.savez(target, **arrays)
    return str(target)


def test_the_file_carries_kind_version_and_the_plants_identity(saved, pendulum):
    header = json.loads(str(_arrays(saved[1])[HEADER]))
    assert header["kind"] == KIND == "lqg_tracker" and header["format_version"] == 1
    assert header["identity"] == pendulum.identity()


@pytest.mark.parametrize("change, field, problem", [
    (lambda a: a.pop("kalman__P0"), "kalman__P0", "is missing"),
    (lambda a: a.update(kalman__V=np.array([[-1.0]])), "kalman__V", "not a valid weight"),
    (lambda a: a.update(kalman__W=np.diag([0.0, -0.1])), "kalman__W", "not a valid weight"),
    (lambda a: a.update(kalman__C=np.zeros((1, 2))), "kalman__C", "zero row"),
    (lambda a: a.update(kalman__C=np.zeros((1, 3))), "kalman__C", "has shape"),
    (lambda a: a.update(kalman__steady_gain=np.zeros((3, 1))), "kalman__steady_gain",
     "has shape"),
    (lambda a: a.update(kalman__t_f=np.float64(-1.0)), "kalman__t_f", "not after t0"),
    (lambda a: a.update(kalman__noise_interval=np.float64(0.0)), "kalman__noise_interval",
     "expected > 0"),
    (lambda a: a.update(kalman__covariance_times=a["kalman__covariance_times"][::-1].copy()),
     "kalman__covariance_times", "nondecreasing"),
    (lambda a: a.update(kalman__covariances=a["kalman__covariances"][1:]),
     "kalman__covariances", "has shape"),
    (lambda a: a.update(kalman__initial_estimate=np.array([np.nan, 0.0])),
     "kalman__initial_estimate", "NaN or inf"),
    (lambda a: a.update(tracker__x_f=np.zeros(3)), "tracker__Q", "has shape"),
    (lambda a: a.update(tracker__S__breaks=a["tracker__S__breaks"] + 0.5),
     "tracker__S__breaks", "not the tracker's"),
])
def test_every_corrupted_field_is_named(saved, tmp_path, change, field, problem):
    corrupt = _corrupt(saved[1], tmp_path, change)
    with pytest.raises(FileFormatError, match=problem) as info:
        LqgTracker.load(corrupt)
    assert info.value.path == corrupt and info.value.field == field


def test_a_mismatched_file_or_plant_is_refused(saved, tmp_path, pendulum):
    lqg, path = saved
    if lqg.kalman.sampled:  # the filter's own gains, checked for the layout it uses
        bad = _corrupt(path, tmp_path, lambda a: a.update(
            kalman__sample_times=a["kalman__sample_times"][::-1].copy()))
        with pytest.raises(FileFormatError, match="rise strictly") as info:
            LqgTracker.load(bad)
    else:
        bad = _corrupt(path, tmp_path, lambda a: a.pop("kalman__gain__breaks"))
        with pytest.raises(FileFormatError, match="is missing") as info:
            LqgTracker.load(bad)
    assert info.value.field.startswith("kalman__")
    tracker_path = lqg.tracker.save(tmp_path / "tracker.npz")
    with pytest.raises(FileFormatError, match="holds a 'two_stage_tracker'"):
        LqgTracker.load(tracker_path)
    with pytest.raises(FileFormatError, match="holds a 'lqg_tracker'"):
        TwoStageTracker.load(path)
    heavy = Pendulum(PendulumParameters(mass=2.0))
    with pytest.raises(IdentityMismatchError):
        LqgTracker.load(path, plant=heavy)
    assert LqgTracker.load(path, plant=heavy, allow_identity_mismatch=True).kalman.t_f \
        == lqg.kalman.t_f


@pytest.mark.parametrize("variant", hostile_files.VARIANTS)
def test_a_hostile_lqg_file_is_refused(saved, tmp_path, variant):
    path, field = hostile_files.variant(variant, saved[1], tmp_path, "kalman__P0")
    hostile_files.assert_refused(LqgTracker.load, path, field)


def pendulum_tip(x):
    return [0.5 * np.sin(x[0]), -0.5 * np.cos(x[0])]


def test_a_design_with_a_nonlinear_measurement_is_not_saved(designs, tmp_path):
    lqg = designs[None]
    measurement = MeasurementModel.from_function(pendulum_tip, 2, 1e-5 * np.eye(2))
    nonlinear = LqgTracker(lqg.tracker, dataclasses.replace(lqg.kalman, measurement=measurement))
    with pytest.raises(ParameterError, match="only a linear"):
        nonlinear.save(tmp_path / "nonlinear")
