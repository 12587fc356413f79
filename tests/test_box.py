"""Box: the shared set type."""

import numpy as np
import pytest

from systems.box import Box
from systems.errors import DimensionError, ParameterError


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
