"""Initial states: one radius for all states or one per state, and bad arguments refused."""

import numpy as np
import pytest

from diagrams.initial_states import offsets_in_region, samples_around_reference
from systems.errors import DimensionError, ParameterError, ParameterTypeError
from systems.trajopt.reference import Reference


def _line() -> Reference:
    times = np.array([0.0, 1.0])
    states = np.array([[0.0, 1.0], [0.0, 0.0]])
    return Reference(times, states, np.array([[1.0, 1.0], [0.0, 0.0]]), np.zeros((1, 2)))


def test_a_per_state_radius_scales_each_state():
    rng = np.random.default_rng(0)
    box = offsets_in_region(rng, 2000, 2, [0.1, 2.0], "box")
    assert np.all(np.abs(box) <= [0.1, 2.0])
    np.testing.assert_allclose(np.max(np.abs(box), axis=0), [0.1, 2.0], rtol=0.01)
    ball = offsets_in_region(rng, 2000, 2, [0.1, 2.0], "ball")
    radius = np.hypot(ball[:, 0] / 0.1, ball[:, 1] / 2.0)  # inside the ellipse
    assert np.all(radius <= 1.0 + 1e-12) and np.max(radius) > 0.99


def test_one_radius_equals_the_same_radius_for_every_state():
    for region in ("box", "ball"):
        one = offsets_in_region(np.random.default_rng(3), 50, 3, 0.4, region)
        each = offsets_in_region(np.random.default_rng(3), 50, 3, [0.4, 0.4, 0.4], region)
        np.testing.assert_array_equal(one, each)


def test_samples_around_a_reference_take_a_per_state_radius():
    samples = samples_around_reference(_line(), [0.0, 0.5], 200, np.random.default_rng(1),
                                       end_time=2.0)
    np.testing.assert_array_equal(samples.initial_states[:, 0], 0.0)
    assert np.max(np.abs(samples.initial_states[:, 1])) > 0.45


@pytest.mark.parametrize("radius, error, match", [
    ([0.1, 0.2, 0.3], DimensionError, "one number or one per state"),
    ([0.1, np.nan], ParameterError, "must not contain NaN"),
    (-0.5, ParameterError, "must be >= 0"),
    ("0.5", ParameterTypeError, None),
    (np.nan, ParameterError, "radius must not be NaN or inf"),
    (np.inf, ParameterError, "radius must not be NaN or inf"),
])
def test_bad_radii_are_refused(radius, error, match):
    with pytest.raises(error, match=match):
        samples_around_reference(_line(), radius, 5, np.random.default_rng(0), end_time=2.0)


def test_bad_counts_times_and_generators_are_refused():
    line, rng = _line(), np.random.default_rng(0)
    with pytest.raises(ParameterTypeError, match="count"):
        samples_around_reference(line, 0.1, 2.5, rng, end_time=2.0)
    with pytest.raises(ParameterError, match="count must be >= 1"):
        samples_around_reference(line, 0.1, 0, rng, end_time=2.0)
    with pytest.raises(ParameterError, match="end_time must be a finite"):
        samples_around_reference(line, 0.1, 3, rng, end_time=np.inf)
    with pytest.raises(ParameterError, match="not after every start time"):
        samples_around_reference(line, 0.1, 3, rng, end_time=1.0, start_time=1.0)
    with pytest.raises(ParameterTypeError, match="rng"):
        samples_around_reference(line, 0.1, 3, np.random.RandomState(0), end_time=2.0)
    with pytest.raises(ParameterError, match="region"):
        samples_around_reference(line, 0.1, 3, rng, end_time=2.0, region="sphere")
