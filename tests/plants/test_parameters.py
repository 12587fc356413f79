"""Every physical parameter and limit of the shipped plants is refused, by name, when it is not a
finite positive number (inf allowed for input limits: no bound); a vector field that raises on
Drake Expressions is a PlantConversionError naming the plant, chained to the original."""

import math

import numpy as np
import pytest
from pydrake.symbolic import Variable

from systems.box import Box
from systems.errors import ParameterError, ParameterTypeError, PlantConversionError
from systems.plants import Pendulum, PendulumParameters, Plant
from systems.plants.cart_pole import SDF_PARAMETERS, cart_pole_vector_field
from systems.plants.catalog import make_plant

NOT_POSITIVE = [0.0, -1.0, math.nan]
NOT_FINITE = [math.inf, -math.inf, math.nan]


@pytest.mark.parametrize("field", ["mass", "length", "gravity"])
@pytest.mark.parametrize("value", NOT_POSITIVE + NOT_FINITE)
def test_pendulum_parameters_must_be_finite_and_positive(field, value):
    with pytest.raises(ParameterError, match=f"PendulumParameters.{field} must be"):
        PendulumParameters(**{field: value})


@pytest.mark.parametrize("value", [-0.1] + NOT_FINITE)
def test_pendulum_damping_must_be_finite_and_non_negative(value):
    with pytest.raises(ParameterError, match="PendulumParameters.damping must be"):
        PendulumParameters(damping=value)
    assert PendulumParameters(damping=0).damping == 0.0


def test_a_string_parameter_is_a_type_error_and_the_accepted_ones_are_floats():
    with pytest.raises(ParameterTypeError, match="PendulumParameters.mass"):
        PendulumParameters(mass="1")
    with pytest.raises(ParameterTypeError, match="Pendulum parameters must be a"):
        Pendulum({"mass": 1.0})
    parameters = PendulumParameters(mass=2, length=1)
    assert type(parameters.mass) is float and parameters.inertia == 2.0


def test_the_mass_inf_of_the_issue_no_longer_gives_a_nan_vector_field():
    with pytest.raises(ParameterError, match="mass must be a finite real number, got inf"):
        Pendulum(PendulumParameters(mass=math.inf))
    assert np.all(np.isfinite(Pendulum().vector_field([1.0, 0.0], [0.0])))


LIMITS = [
    ("pendulum", "input_limit"), ("nonlinear3d", "input_limit"), ("unicycle", "input_limit"),
    ("cartpole", "force_limit"), ("cart_pole_sdf", "force_limit"),
    ("acrobot_system", "torque_limit"), ("acrobot_urdf", "torque_limit"),
    ("quadrotor", "force_limit"),
]


@pytest.mark.parametrize("plant, limit", LIMITS)
@pytest.mark.parametrize("value", NOT_POSITIVE + ["5"])
def test_every_input_limit_must_be_positive(plant, limit, value):
    error = ParameterTypeError if isinstance(value, str) else ParameterError
    with pytest.raises(error, match=f"{limit} must be"):
        make_plant(plant, **{limit: value})


@pytest.mark.parametrize("plant, limit", LIMITS[:3])
def test_an_infinite_input_limit_means_no_bound(plant, limit):
    assert make_plant(plant, **{limit: math.inf}).input_box.upper[0] == math.inf


@pytest.mark.parametrize("plant, parameter, bad", [
    ("double_integrator_drag", "drag", [-0.5] + NOT_FINITE),
    ("kinematic_car_5d", "length", NOT_POSITIVE + NOT_FINITE),
])
def test_the_physical_constants_of_the_function_plants_must_be_finite(plant, parameter, bad):
    for value in bad:
        with pytest.raises(ParameterError, match=f"{parameter} must be"):
            make_plant(plant, **{parameter: value})
    assert make_plant("double_integrator_drag", drag=0.0).name == "double_integrator_drag"


@pytest.mark.parametrize("key", sorted(SDF_PARAMETERS))
def test_custom_cart_pole_parameters_are_checked(key):
    x, u = np.zeros(4), np.zeros(1)
    for value in (0.0, math.inf, math.nan):
        with pytest.raises(ParameterError, match=rf"cart-pole parameters\['{key}'\] must be"):
            cart_pole_vector_field(x, u, {**SDF_PARAMETERS, key: value})
    with pytest.raises(ParameterError, match="must have the keys"):
        cart_pole_vector_field(x, u, {k: v for k, v in SDF_PARAMETERS.items() if k != key})
    np.testing.assert_array_equal(cart_pole_vector_field(x, u, dict(SDF_PARAMETERS)),
                                  cart_pole_vector_field(x, u, SDF_PARAMETERS))


def _raises(x, u):
    raise ZeroDivisionError("the user's f divided by zero")


def _branches(x, u):
    return [x[0] if x[0] > 0 else -x[0]]


def _foreign(x, u):
    return [x[0] + Variable("k")]


@pytest.mark.parametrize("field, cause, match", [
    (_raises, ZeroDivisionError, "raised ZeroDivisionError: the user's f divided by zero"),
    (_branches, RuntimeError, "raised RuntimeError"),
    (_foreign, None, r"depends on the variables \['k'\]"),
])
def test_a_vector_field_that_fails_on_expressions_names_the_plant(field, cause, match):
    with pytest.raises(PlantConversionError, match=f"my_plant: the vector field f.* {match}") \
            as info:
        Plant("my_plant", field, ("x",), ("u",), Box([-1.0], [1.0])).drake_system()
    assert info.value.source == "my_plant"
    if cause is not None:
        assert isinstance(info.value.__cause__, cause)
