"""The sampled region-of-attraction bisection on x' = -x + x^3, whose true region is |x| < 1."""

from dataclasses import dataclass

import numpy as np
import pytest
from pydrake.systems.primitives import MatrixGain

from diagrams.closed_loop import assemble_closed_loop
from diagrams.initial_states import offsets_in_region
from diagrams.monte_carlo import MonteCarloOptions, MonteCarloSamples, run_monte_carlo
from diagrams.region_of_attraction import RegionOfAttractionOptions, estimate_radii
from diagrams.tracking_judge import TrackingJudge
from systems.box import Box
from systems.errors import ParameterError
from systems.plants import Plant
from systems.trajopt.reference import Reference

TRUE_RADIUS = 1.0
INSIDE_MARGIN = 1e-3  # starts with |x0| < 1 - margin reach |x| < 1e-2 within the settle time


def _cubic() -> Plant:
    return Plant("cubic", lambda x, u: [-x[0] + x[0] ** 3 + u[0]], ("x",), ("u",),
                 Box([-np.inf], [np.inf]))


@dataclass(frozen=True)
class _OpenLoop:
    def build(self):
        return assemble_closed_loop(_cubic(), MatrixGain(np.zeros((1, 1))))


def _rest_at_zero() -> Reference:
    return Reference(np.array([0.0, 1.0]), np.zeros((1, 2)), np.zeros((1, 2)),
                     np.zeros((1, 2)), goal=np.zeros(1))


@pytest.mark.slow
def test_bisection_brackets_the_true_radius():
    options = RegionOfAttractionOptions(samples_per_trial=12, radius_upper=2.0,
                                        bisection_steps=5, settle_time=10.0)
    resolution = options.radius_upper / 2**options.bisection_steps
    estimate = estimate_radii(_OpenLoop(), TrackingJudge(np.zeros(1), 1e-2), _rest_at_zero(),
                              [0.0, 0.5], np.random.default_rng(0), options,
                              MonteCarloOptions())
    # every radius below 1 converges, so only radii above 1 - margin can be rejected
    assert np.all(estimate.rejected > TRUE_RADIUS - INSIDE_MARGIN)
    assert np.all(estimate.radii < estimate.rejected)
    assert np.all(estimate.radii >= TRUE_RADIUS - resolution - INSIDE_MARGIN)
    assert estimate.runs <= 2 * 12 * (options.bisection_steps + 1)


def _all_samples_bisection(factory, judge, reference, starts, rng, options):
    """The bisection as it reads: every one of the N samples at every trial radius."""
    count, n = options.samples_per_trial, reference.num_states
    directions = np.stack([offsets_in_region(rng, count, n, 1.0, options.region)
                           for _ in starts])
    seeds = rng.integers(0, 2**62, size=(starts.size, count))
    accepted, rejected = np.zeros(starts.size), np.full(starts.size, np.inf)
    trial, runs = np.full(starts.size, options.radius_upper), 0
    for _ in range(options.bisection_steps + 1):
        samples = MonteCarloSamples(
            (reference.x(starts).T[:, None, :] + trial[:, None, None] * directions)
            .reshape(-1, n), np.repeat(starts, count),
            np.full(starts.size * count, reference.t_f + options.settle_time), seeds.reshape(-1))
        success = run_monte_carlo(factory, judge, samples, MonteCarloOptions()).success
        runs += len(samples)
        converged = np.asarray(success).reshape(starts.size, count).all(axis=1)
        accepted = np.where(converged, trial, accepted)
        rejected = np.where(converged, rejected, np.minimum(rejected, trial))
        if np.isinf(rejected).all():
            break
        trial = 0.5 * (accepted + np.where(np.isinf(rejected), options.radius_upper, rejected))
    return accepted, rejected, runs


@pytest.mark.slow
def test_failing_directions_first_decides_as_running_every_sample():
    """The two-call trials (the directions that failed before first) give the radii of the
    plain bisection on every sample, exactly, and spend fewer runs."""
    options = RegionOfAttractionOptions(samples_per_trial=20, radius_upper=3.0,
                                        bisection_steps=6, settle_time=10.0)
    starts = np.array([0.0, 0.3, 0.6])
    judge, reference = TrackingJudge(np.zeros(1), 1e-2), _rest_at_zero()
    estimate = estimate_radii(_OpenLoop(), judge, reference, starts, np.random.default_rng(3),
                              options, MonteCarloOptions())
    radii, rejected, runs = _all_samples_bisection(_OpenLoop(), judge, reference, starts,
                                                   np.random.default_rng(3), options)
    np.testing.assert_array_equal(estimate.radii, radii)
    np.testing.assert_array_equal(estimate.rejected, rejected)
    assert estimate.runs < runs


def test_start_times_outside_the_reference_raise():
    with pytest.raises(ParameterError, match="start_times"):
        estimate_radii(_OpenLoop(), TrackingJudge(np.zeros(1), 1e-2), _rest_at_zero(), [2.0],
                       np.random.default_rng(0), RegionOfAttractionOptions(),
                       MonteCarloOptions())


@pytest.mark.parametrize("name, value", [
    ("samples_per_trial", 2.5), ("samples_per_trial", 0), ("bisection_steps", 100),
    ("radius_upper", np.inf), ("radius_upper", np.nan), ("settle_time", 0.0),
    ("settle_time", np.nan), ("region", "sphere"),
])
def test_bad_options_raise_typed_errors(name, value):
    with pytest.raises(ParameterError, match=f"RegionOfAttractionOptions.{name}"):
        RegionOfAttractionOptions(**{name: value})


def test_non_finite_start_times_raise():
    with pytest.raises(ParameterError, match="start_times must not contain NaN"):
        estimate_radii(_OpenLoop(), TrackingJudge(np.zeros(1), 1e-2), _rest_at_zero(),
                       [np.nan], np.random.default_rng(0), RegionOfAttractionOptions(),
                       MonteCarloOptions())
