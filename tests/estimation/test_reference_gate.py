"""The Kalman filter and LQG designs refuse a failed reference unless allowed."""

import numpy as np
import pytest

from systems.errors import FailedReferenceError, ReferenceQualityWarning
from systems.estimation import (
    KalmanFilterOptions,
    MeasurementModel,
    ProcessNoise,
    design_kalman_filter,
    design_lqg_tracker,
    lqg_from_tracker,
)
from systems.lqr import TwoStageTrackerOptions, design_two_stage_tracker
from systems.trajopt.catalog import pendulum_swing_up
from tests.failed_references import GOAL_INPUT, failed_swing_up

TRACKER = TwoStageTrackerOptions(np.diag([10.0, 1.0]), [[20.0]], goal_input=GOAL_INPUT)
FILTER = (MeasurementModel([[1.0, 0.0]], [[0.01]]), ProcessNoise(np.diag([0.0, 0.5])),
          KalmanFilterOptions(np.diag([0.1, 0.1])))


def test_the_kalman_filter_refuses_a_failed_reference_unless_allowed():
    plant = pendulum_swing_up().plant
    with pytest.raises(FailedReferenceError, match="design_kalman_filter"):
        design_kalman_filter(plant, failed_swing_up(), *FILTER)
    with pytest.warns(ReferenceQualityWarning):
        design = design_kalman_filter(plant, failed_swing_up(), *FILTER, goal_input=GOAL_INPUT,
                                      allow_failed_reference=True)
    assert np.all(np.isfinite(design.gain(0.0)))


def test_the_lqg_designs_refuse_a_failed_reference_unless_allowed():
    plant = pendulum_swing_up().plant
    with pytest.raises(FailedReferenceError, match="design_two_stage_tracker"):
        design_lqg_tracker(plant, failed_swing_up(), TRACKER, *FILTER)
    with pytest.warns(ReferenceQualityWarning):
        tracker = design_two_stage_tracker(plant, failed_swing_up(), TRACKER,
                                           allow_failed_reference=True)
    with pytest.raises(FailedReferenceError, match="design_kalman_filter"):
        lqg_from_tracker(plant, failed_swing_up(), tracker, *FILTER)
    with pytest.warns(ReferenceQualityWarning):
        lqg = design_lqg_tracker(plant, failed_swing_up(), TRACKER, *FILTER,
                                 allow_failed_reference=True)
    assert lqg.tracker.reference_quality == "failed"
