"""Fixtures of the estimation tests (the cases are in tests/estimation/cases.py)."""

import pytest

from systems.plants import Pendulum
from systems.trajopt.catalog import cartpole_swing_up, pendulum_swing_up
from tests.estimation.cases import swing_up


@pytest.fixture(scope="session")
def pendulum():
    return Pendulum()


@pytest.fixture(scope="session")
def pendulum_reference():
    return swing_up(pendulum_swing_up())


@pytest.fixture(scope="session")
def cartpole_reference():
    return swing_up(cartpole_swing_up(num_segments=20))
