"""The Goddard rocket: its equations by hand at a point, the catalog entry, COPS's optimum."""

import numpy as np
import pytest

from systems.errors import ParameterError
from systems.plants.catalog import make_plant
from systems.plants.goddard import COPS_ALTITUDE, DRY_MASS
from systems.trajopt import MultipleShootingOptions, solve_trajectory
from systems.trajopt.catalog import goddard_problem


def test_the_vector_field_by_hand_at_one_point():
    plant = make_plant("goddard_rocket")
    # h = 1: drag 0.5 * 620 * v^2, gravity 1; c = 0.5
    f = plant.f([1.0, 0.1, 0.8], [1.0])
    assert np.allclose(f, [0.1, (1.0 - 310.0 * 0.01) / 0.8 - 1.0, -2.0], rtol=1e-14)
    # higher up the drag decays as exp(-500 (h - 1)) and gravity as 1 / h^2
    f = plant.f([1.01, 0.1, 0.8], [0.0])
    assert f[1] == pytest.approx(-3.1 * np.exp(-5.0) / 0.8 - 1.0 / 1.01**2, rel=1e-14)


def test_its_limit_is_a_parameter():
    assert make_plant("goddard_rocket", max_thrust=2.0).input_box.upper[0] == 2.0
    with pytest.raises(ParameterError):
        make_plant("goddard_rocket", max_thrust=-1.0)


@pytest.mark.slow
def test_maximum_altitude_is_copss():
    plant = make_plant("goddard_rocket")
    reference = solve_trajectory(goddard_problem(plant, 30), MultipleShootingOptions())
    assert reference.states[0, -1] == pytest.approx(COPS_ALTITUDE, rel=1e-3)
    assert reference.states[2, -1] == pytest.approx(DRY_MASS, abs=1e-6)
    assert 0.15 < reference.t_f < 0.25
