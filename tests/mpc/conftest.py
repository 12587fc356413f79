"""Fixtures of the MPC tests: the pendulum swing-up (tests/lqr's collocated reference), the
two-stage tracker on it with inputs that never bind (a wide box), with the paper's |u| <= 5
and with |u| <= 3, which binds."""

import numpy as np
import pytest

from systems.lqr import TwoStageTrackerOptions, design_two_stage_tracker
from systems.plants import Pendulum
from tests.lqr.conftest import collocated_swing_up

WEIGHTS = (np.diag([10.0, 1.0]), np.array([[20.0]]))
WIDE_INPUT = 1e3
TIGHT_INPUT = 3.0
"""|u| <= 3 N m: below the swing-up's peak input (about 3.8 N m with |u| <= 5), so it binds."""


@pytest.fixture(scope="session")
def paper_pendulum():
    return Pendulum()


@pytest.fixture(scope="session")
def wide_pendulum():
    """The same dynamics with |u| <= 1000: the input box never binds."""
    return Pendulum(input_limit=WIDE_INPUT)


@pytest.fixture(scope="session")
def swing_up_reference(paper_pendulum):
    return collocated_swing_up(paper_pendulum)


@pytest.fixture(scope="session")
def wide_tracker(wide_pendulum, swing_up_reference):
    return design_two_stage_tracker(wide_pendulum, swing_up_reference,
                                    TwoStageTrackerOptions(Q=WEIGHTS[0], R=WEIGHTS[1]))


@pytest.fixture(scope="session")
def paper_tracker(paper_pendulum, swing_up_reference):
    return design_two_stage_tracker(paper_pendulum, swing_up_reference,
                                    TwoStageTrackerOptions(Q=WEIGHTS[0], R=WEIGHTS[1]))


@pytest.fixture(scope="session")
def tight_pendulum():
    return Pendulum(input_limit=TIGHT_INPUT)


@pytest.fixture(scope="session")
def tight_tracker(tight_pendulum, swing_up_reference):
    return design_two_stage_tracker(tight_pendulum, swing_up_reference,
                                    TwoStageTrackerOptions(Q=WEIGHTS[0], R=WEIGHTS[1]))
