"""certify_funnel refuses a tracker designed along a failed reference unless allowed again."""

import numpy as np
import pytest

from systems.certificates import CertificateOptions, certify_funnel, certify_goal_region
from systems.errors import FailedReferenceError, ReferenceQualityWarning
from systems.lqr import TwoStageTrackerOptions, design_two_stage_tracker
from systems.trajopt.catalog import pendulum_swing_up
from tests.failed_references import GOAL_INPUT, failed_swing_up


def test_a_funnel_along_a_failed_reference_is_refused():
    plant = pendulum_swing_up().plant
    with pytest.warns(ReferenceQualityWarning):
        tracker = design_two_stage_tracker(
            plant, failed_swing_up(), TwoStageTrackerOptions(
                np.diag([10.0, 1.0]), [[20.0]], goal_input=GOAL_INPUT),
            allow_failed_reference=True)
    goal = certify_goal_region(plant, tracker)
    with pytest.raises(FailedReferenceError, match="certify_funnel.*allow_failed_reference"):
        certify_funnel(plant, tracker, goal, CertificateOptions(knots=2))
