"""design_mpc refuses a tracker designed along a failed reference unless allowed again."""

import numpy as np
import pytest

from systems.errors import FailedReferenceError, ReferenceQualityWarning
from systems.lqr import TwoStageTrackerOptions, design_two_stage_tracker
from systems.mpc import MpcOptions, design_mpc
from systems.trajopt.catalog import pendulum_swing_up
from tests.failed_references import GOAL_INPUT, failed_swing_up


def test_an_mpc_along_a_failed_reference_is_refused_unless_allowed():
    plant = pendulum_swing_up().plant
    with pytest.warns(ReferenceQualityWarning):
        tracker = design_two_stage_tracker(
            plant, failed_swing_up(), TwoStageTrackerOptions(
                np.diag([10.0, 1.0]), [[20.0]], goal_input=GOAL_INPUT),
            allow_failed_reference=True)
    with pytest.raises(FailedReferenceError, match="design_mpc.*replay"):
        design_mpc(plant, tracker, MpcOptions(sample_period=0.05))
    with pytest.warns(ReferenceQualityWarning, match="design_mpc"):
        design = design_mpc(plant, tracker, MpcOptions(sample_period=0.05),
                            allow_failed_reference=True)
    assert design.Ad.shape[1:] == (2, 2)
