"""Two-stage LQR tracking (chapter 3): LQR at the goal, finite-horizon LQR along the reference.

``design_two_stage_tracker(plant, reference, TwoStageTrackerOptions(Q, R))``
returns a :class:`TwoStageTracker`, plain saveable data whose
``controller_system()`` is the tracking law as a Drake System.
"""

from systems.lqr.stage1 import Stage1Result, design_stage1
from systems.lqr.stage2 import Stage2Result, design_stage2
from systems.lqr.tracker import TwoStageTracker, TwoStageTrackerOptions, design_two_stage_tracker
from systems.weights import (
    validated_positive_definite,
    validated_positive_semidefinite,
    validated_weights,
)

__all__ = [
    "Stage1Result",
    "Stage2Result",
    "TwoStageTracker",
    "TwoStageTrackerOptions",
    "design_stage1",
    "design_stage2",
    "design_two_stage_tracker",
    "validated_positive_definite",
    "validated_positive_semidefinite",
    "validated_weights",
]
