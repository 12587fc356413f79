"""design_two_stage_tracker refuses a failed reference, warns on an acceptable one, and the
tracker carries the verdict (through its file too) for the designs built on it."""

import numpy as np
import pytest

from systems.errors import FailedReferenceError, ReferenceQualityWarning
from systems.lqr import TwoStageTracker, TwoStageTrackerOptions, design_two_stage_tracker
from systems.trajopt.catalog import pendulum_swing_up
from tests.failed_references import GOAL_INPUT, acceptable_swing_up, failed_swing_up

OPTIONS = TwoStageTrackerOptions(Q=np.diag([10.0, 1.0]), R=np.array([[20.0]]),
                                 goal_input=GOAL_INPUT)


def test_a_failed_reference_is_refused_with_the_replay_error():
    reference = failed_swing_up()
    plant = pendulum_swing_up().plant
    with pytest.raises(FailedReferenceError, match="design_two_stage_tracker.*replay") as caught:
        design_two_stage_tracker(plant, reference, OPTIONS)
    assert f"{reference.replay_final_error:.3g}" in str(caught.value)


def test_allowed_explicitly_it_designs_with_a_warning_and_the_tracker_remembers(tmp_path):
    plant = pendulum_swing_up().plant
    with pytest.warns(ReferenceQualityWarning, match="allow_failed_reference=True"):
        tracker = design_two_stage_tracker(plant, failed_swing_up(), OPTIONS,
                                           allow_failed_reference=True)
    assert tracker.reference_quality == "failed"
    loaded = TwoStageTracker.load(tracker.save(tmp_path / "tracker"))
    assert (loaded.reference_quality, loaded.reference_reason) == (
        "failed", tracker.reference_reason)
    with pytest.raises(FailedReferenceError, match="later_design"):
        loaded.check_reference("later_design")


def test_an_acceptable_reference_warns():
    plant = pendulum_swing_up().plant
    with pytest.warns(ReferenceQualityWarning, match="'acceptable'"):
        tracker = design_two_stage_tracker(plant, acceptable_swing_up(), OPTIONS)
    assert tracker.reference_quality == "acceptable"
