"""The plants catalog: every name builds the one model it names, limits as parameters."""

import numpy as np
import pytest

from systems.errors import ParameterError
from systems.plants.cart_pole import SDF_PARAMETERS, cart_pole_vector_field
from systems.plants.catalog import PLANTS, make_plant


@pytest.mark.parametrize("name", sorted(PLANTS))
def test_each_name_builds_the_plant_of_that_name(name):
    assert make_plant(name).name == name


def test_limits_are_parameters_not_names():
    assert make_plant("cart_pole_sdf", force_limit=40.0).input_box.upper[0] == 40.0
    assert make_plant("cart_pole_sdf").input_box.upper[0] == 80.0
    a, b = make_plant("cart_pole_sdf", force_limit=40.0), make_plant("cart_pole_sdf")
    assert a.identity()["dynamics_sha256"] == b.identity()["dynamics_sha256"]


def test_the_sdf_cart_pole_is_the_textbook_equations_with_its_parameters():
    plant = make_plant("cart_pole_sdf")
    rng = np.random.default_rng(0)
    X = rng.uniform(-1.0, 1.0, (200, 4)) * [1.5, 2 * np.pi, 5.0, 10.0]
    U = rng.uniform(-80.0, 80.0, (200, 1))
    textbook = np.array(cart_pole_vector_field(X.T, U.T, SDF_PARAMETERS)).T
    assert np.allclose(plant.f_batch(X, U), textbook, rtol=1e-10, atol=1e-10)


def test_an_unknown_name_is_refused():
    with pytest.raises(ParameterError, match="unknown plant"):
        make_plant("segway")
