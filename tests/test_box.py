"""Box: the shared set type."""

import numpy as np
import pytest

from systems.box import Box
from systems.errors import DimensionError, ParameterError, ParameterTypeError


def test_box_contains_and_samples_inside():
    box = Box([0, -1], [2, 1])
    assert box.contains([1, 0]) and not box.contains([3, 0])
    points = box.sample(np.random.default_rng(0), 100)
    assert np.all(box.contains(points))
    np.testing.assert_allclose(Box.around([1, 1], 0.5).lower, [0.5, 0.5])


def test_box_rejects_bad_bounds():
    with pytest.raises(ParameterError, match="inverted"):
        Box([1.0], [0.0])
    with pytest.raises(DimensionError):
        Box([0.0, 1.0], [1.0])
    with pytest.raises(ParameterError, match="radius"):
        Box.around([0.0], -1.0)
    with pytest.raises(ParameterError, match="unbounded"):
        Box([-np.inf], [0.0]).sample(np.random.default_rng(0), 1)


@pytest.mark.parametrize("lower, upper, name", [
    (["a"], ["b"], "Box lower"),
    (["0"], ["1"], "Box lower"),  # numeric strings too: np.asarray(["0"], float) accepts them
    ([0.0], "1", "Box upper"),
    ([0.0], [None], "Box upper"),
])
def test_box_refuses_strings_with_a_type_error_naming_the_argument(lower, upper, name):
    with pytest.raises(ParameterTypeError, match=f"{name} must be an array of real numbers"):
        Box(lower, upper)


def test_box_around_refuses_strings_and_a_radius_of_another_length():
    with pytest.raises(ParameterTypeError, match="Box.around center"):
        Box.around(["a"], 1.0)
    with pytest.raises(ParameterTypeError, match="Box.around radius"):
        Box.around([0.0], "1")
    with pytest.raises(DimensionError, match="one number or one per component"):
        Box.around([0.0, 0.0], [1.0, 1.0, 1.0])
    np.testing.assert_array_equal(Box.around([0.0, 0.0], [1.0, 2.0]).upper, [1.0, 2.0])
