"""estimate_radii refuses a failed reference unless allowed."""

import numpy as np
import pytest

from diagrams.monte_carlo import MonteCarloOptions
from diagrams.region_of_attraction import RegionOfAttractionOptions, estimate_radii
from diagrams.tracking_judge import TrackingJudge
from systems.errors import FailedReferenceError, ParameterError, ReferenceQualityWarning
from tests.failed_references import failed_swing_up


def test_a_region_of_attraction_along_a_failed_reference_is_refused():
    reference = failed_swing_up()
    arguments = (None, TrackingJudge(reference.goal, 1e-2), reference)
    with pytest.raises(FailedReferenceError, match="estimate_radii"):
        estimate_radii(*arguments, [0.0], np.random.default_rng(0),
                       RegionOfAttractionOptions(), MonteCarloOptions())
    # allowed, it passes the gate with a warning and stops at the next check
    with pytest.warns(ReferenceQualityWarning), pytest.raises(ParameterError, match="start"):
        estimate_radii(*arguments, [-1.0], np.random.default_rng(0),
                       RegionOfAttractionOptions(), MonteCarloOptions(),
                       allow_failed_reference=True)
