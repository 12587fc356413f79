"""build_tube (and the case builders on it) refuse a failed reference unless allowed."""

import numpy as np
import pytest

from systems.abcd import TubeOptions, build_tube
from systems.errors import FailedReferenceError, ReferenceQualityWarning
from tests.failed_references import failed_swing_up

OPTIONS = TubeOptions(eta=[0.05, 0.05], radius_cells=[3, 3], node_spacing=0.1)


def test_a_tube_around_a_failed_reference_is_refused_unless_allowed():
    reference = failed_swing_up()
    with pytest.raises(FailedReferenceError, match="build_tube"):
        build_tube(reference, OPTIONS)
    with pytest.warns(ReferenceQualityWarning, match="build_tube"):
        tube = build_tube(reference, OPTIONS, allow_failed_reference=True)
    assert np.all(tube.contains(reference.states.T[[0, -1]]))
