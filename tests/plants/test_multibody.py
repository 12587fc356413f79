"""Plant.from_multibody: cart-pole and acrobot against their textbook equations and Drake."""

import pickle
from pathlib import Path

import numpy as np
import pydrake
import pytest
from pydrake.examples import AcrobotPlant
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.controllers import (
    FiniteHorizonLinearQuadraticRegulator,
    FiniteHorizonLinearQuadraticRegulatorOptions,
)
from pydrake.trajectories import PiecewisePolynomial

from systems.box import Box
from systems.errors import PlantConversionError
from systems.lqr.stage1 import design_stage1
from systems.plants import Plant
from tests.plants.conftest import chain_urdf, multibody_from_text

CARTPOLE = "package://drake/examples/multibody/cart_pole/cart_pole.sdf"
ACROBOT = "package://drake/examples/acrobot/Acrobot.urdf"
AGREEMENT = 1e-10  # two exact formulas for the same dynamics, evaluated in floating point


def _cart_pole_textbook(x, u, mc=10.0, mp=1.0, length=0.5, g=9.81):
    """Cart-pole with a point mass on a massless pole, theta from the downward vertical."""
    _, theta, xdot, thetadot = x
    s, c = np.sin(theta), np.cos(theta)
    denominator = mc + mp * s**2
    xddot = (u[0] + mp * s * (length * thetadot**2 + g * c)) / denominator
    thetaddot = (-u[0] * c - mp * length * thetadot**2 * c * s - (mc + mp) * g * s) / (
        length * denominator)
    return np.array([xdot, thetadot, xddot, thetaddot])


def test_cart_pole_sdf_equals_the_textbook_equations():
    plant = Plant.from_multibody(CARTPOLE)
    assert plant.state_names == ("CartSlider_x", "PolePin_q", "CartSlider_v", "PolePin_w")
    assert plant.input_names == ("CartSlider",) and plant.name == "CartPole"
    assert not plant.input_box.is_bounded  # the SDF gives the slider no effort limit
    rng = np.random.default_rng(0)
    X = rng.uniform([-2, -np.pi, -3, -6], [2, np.pi, 3, 6], (300, 4))
    U = rng.uniform(-20, 20, (300, 1))
    expected = np.array([_cart_pole_textbook(x, u) for x, u in zip(X, U, strict=True)])
    np.testing.assert_allclose(plant.f_batch(X, U), expected, rtol=AGREEMENT, atol=AGREEMENT)


def test_acrobot_urdf_equals_drakes_acrobot_plant_and_the_sdf():
    urdf = Plant.from_multibody(ACROBOT)
    sdf = Plant.from_multibody(ACROBOT.replace(".urdf", ".sdf"))
    system = Plant.from_system(AcrobotPlant())
    rng = np.random.default_rng(1)
    X = rng.uniform([-np.pi, -np.pi, -4, -4], [np.pi, np.pi, 4, 4], (300, 4))
    U = rng.uniform(-10, 10, (300, 1))
    reference = system.f_batch(X, U)
    np.testing.assert_allclose(urdf.f_batch(X, U), reference, rtol=AGREEMENT, atol=AGREEMENT)
    np.testing.assert_allclose(sdf.f_batch(X, U), reference, rtol=AGREEMENT, atol=AGREEMENT)


def test_three_link_chain_agrees_with_multibody_plant_and_effort_limits_bound_inputs():
    model = multibody_from_text(chain_urdf(3, effort=2.5))
    plant = Plant.from_multibody(model)
    np.testing.assert_array_equal(plant.input_box.upper, [2.5] * 3)
    context = model.CreateDefaultContext()
    rng = np.random.default_rng(2)
    for _ in range(20):
        x, u = rng.uniform(-3, 3, 6), rng.uniform(-2.5, 2.5, 3)
        model.SetPositionsAndVelocities(context, x)
        model.get_actuation_input_port().FixValue(context, u)
        expected = model.EvalTimeDerivatives(context).CopyToVector()
        np.testing.assert_allclose(plant.f(x, u), expected, rtol=1e-9, atol=1e-9)


def test_file_paths_work_and_missing_files_are_named():
    path = Path(pydrake.__file__).parent / "share/drake/examples/acrobot/Acrobot.urdf"
    plant = Plant.from_multibody(path, name="acrobot", input_box=Box([-5], [5]))
    assert plant.name == "acrobot" and plant.input_box.upper[0] == 5
    with pytest.raises(PlantConversionError, match="no model file"):
        Plant.from_multibody("/nonexistent/model.urdf")
    with pytest.raises(PlantConversionError, match="could not parse"):
        Plant.from_multibody("package://drake/examples/no_such_model.sdf")


@pytest.mark.parametrize("text, message, route", [
    (chain_urdf(2, actuated=()), "no actuators", "auto"),
    (chain_urdf(2, floating=True), "floating base", "auto"),
    (chain_urdf(4), r"nv = 4 velocities.*nv <= 3", "symbolic"),
    (chain_urdf(2, masses=[0.0, 1.0]), r"moving bodies \['l0'\] have no mass", "auto"),
])
def test_unsupported_models_are_refused_clearly(text, message, route):
    with pytest.raises(PlantConversionError, match=message):
        Plant.from_multibody(multibody_from_text(text), route=route)


def test_discrete_or_unfinalized_plants_are_refused():
    discrete = MultibodyPlant(0.01)
    Parser(discrete).AddModelsFromUrl(ACROBOT)
    with pytest.raises(PlantConversionError, match="not finalized"):
        Plant.from_multibody(discrete)
    discrete.Finalize()
    with pytest.raises(PlantConversionError, match="discrete"):
        Plant.from_multibody(discrete)


def test_pickled_plant_rebuilds_from_its_source():
    plant = Plant.from_multibody(CARTPOLE)
    copy = pickle.loads(pickle.dumps(plant))
    assert copy.identity() == plant.identity()
    X = np.random.default_rng(3).uniform(-1, 1, (40, 4))
    np.testing.assert_array_equal(copy.f_batch(X, [1.0]), plant.f_batch(X, [1.0]))


def test_upright_lqr_and_finite_horizon_lqr_through_autodiff():
    plant = Plant.from_multibody(CARTPOLE)
    upright = np.array([0.0, np.pi, 0.0, 0.0])
    stage1 = design_stage1(plant, upright, [0.0], np.diag([10.0, 10.0, 1.0, 1.0]),
                           np.array([[1.0]]))
    assert np.max(stage1.closed_loop_eigenvalues.real) < 0
    system = plant.drake_system()
    context = system.CreateDefaultContext()
    options = FiniteHorizonLinearQuadraticRegulatorOptions()
    options.Qf = stage1.S
    options.x0 = PiecewisePolynomial(upright)
    options.u0 = PiecewisePolynomial(np.zeros(1))
    result = FiniteHorizonLinearQuadraticRegulator(system, context, 0.0, 1.0, stage1.Q,
                                                   stage1.R, options)
    np.testing.assert_allclose(result.S.value(1.0), stage1.S, rtol=1e-9)
    np.testing.assert_allclose(result.S.value(0.0), stage1.S, rtol=1e-6)
