"""The numeric MultibodyPlant route: agreement with the symbolic route and with Drake."""

import pickle

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from systems.errors import GrowthBoundError, SymbolicFormError
from systems.plants import Plant
from systems.plants.models import model_path

CARTPOLE = "package://drake/examples/multibody/cart_pole/cart_pole.sdf"
ACROBOT = "package://drake/examples/acrobot/Acrobot.urdf"
AGREEMENT = 1e-9


def _models():
    return [str(model_path("pendulum.urdf")), CARTPOLE, ACROBOT,
            str(model_path("cart_double_pendulum.urdf"))]


def _points(plant, rng, count):
    X = rng.uniform(-2.0, 2.0, (count, plant.n))
    U = rng.uniform(-3.0, 3.0, (count, plant.m))
    return X, U


def test_numeric_and_symbolic_routes_agree_in_f_and_jacobians():
    rng = np.random.default_rng(5)
    for model in _models():
        symbolic = Plant.from_multibody(model, route="symbolic")
        numeric = Plant.from_multibody(model, route="numeric")
        assert (symbolic.route, numeric.route) == ("symbolic", "numeric")
        assert numeric.state_names == symbolic.state_names
        X, U = _points(symbolic, rng, 6)
        np.testing.assert_allclose(numeric.f_batch(X, U), symbolic.f_batch(X, U),
                                   rtol=AGREEMENT, atol=AGREEMENT)
        for x, u in zip(X, U, strict=True):
            expected = np.hstack(symbolic.jacobians(x, u))
            np.testing.assert_allclose(np.hstack(numeric.jacobians(x, u)), expected,
                                       rtol=AGREEMENT, atol=AGREEMENT)


def test_numeric_f_is_drakes_own_time_derivatives():
    path = model_path("planar_arm4.urdf")
    plant = Plant.from_multibody(path)  # nv = 4: auto takes the numeric route
    assert plant.route == "numeric" and (plant.n, plant.m) == (8, 4)
    np.testing.assert_array_equal(plant.input_box.upper, [40.0, 25.0, 15.0, 8.0])
    reference = MultibodyPlant(0.0)  # an independent parse, without SceneGraph
    Parser(reference).AddModels(str(path))
    reference.Finalize()
    context = reference.CreateDefaultContext()
    rng = np.random.default_rng(2)
    X, U = _points(plant, rng, 5)
    for x, u, f in zip(X, U, plant.f_batch(X, U), strict=True):
        reference.SetPositionsAndVelocities(context, x)
        reference.get_actuation_input_port().FixValue(context, u)
        expected = reference.EvalTimeDerivatives(context).CopyToVector()
        np.testing.assert_allclose(f, expected, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(plant.f(x, u), expected, rtol=1e-12, atol=1e-12)


def test_numeric_plant_reaches_its_multibody_plant_and_pickles_with_its_identity():
    plant = Plant.from_multibody(model_path("planar_arm4.urdf"))
    field = plant.numeric_field
    assert field.plant.num_velocities() == 4 and field.context is not None
    clone = pickle.loads(pickle.dumps(plant))
    assert clone.identity() == plant.identity()
    other = Plant.from_multibody(model_path("cart_double_pendulum.urdf"), route="numeric")
    assert other.identity()["dynamics_sha256"] != plant.identity()["dynamics_sha256"]
    with pytest.raises(SymbolicFormError, match="numeric route"):
        _ = plant.symbolic_dynamics
    with pytest.raises(GrowthBoundError, match="growth_bound="):
        plant.derived_growth_bound()


def test_the_identity_does_not_depend_on_how_the_file_was_named(tmp_path, monkeypatch):
    path = model_path("planar_arm4.urdf")
    monkeypatch.chdir(path.parent)
    relative = Plant.from_multibody("planar_arm4.urdf")
    assert relative.identity() == Plant.from_multibody(path).identity()
    heavier = tmp_path / "heavier.urdf"
    heavier.write_text(path.read_text().replace('<mass value="0.6"/>', '<mass value="0.7"/>'))
    other = Plant.from_multibody(heavier, name=relative.name)
    assert other.identity()["dynamics_sha256"] != relative.identity()["dynamics_sha256"]


def test_a_plant_object_is_evaluated_in_place_and_names_the_file_to_pickle():
    path = model_path("planar_arm4.urdf")
    mbp = MultibodyPlant(0.0)
    Parser(mbp).AddModels(str(path))
    mbp.Finalize()
    plant, from_file = Plant.from_multibody(mbp), Plant.from_multibody(path)
    rng = np.random.default_rng(7)
    X, U = _points(plant, rng, 4)
    np.testing.assert_allclose(plant.f_batch(X, U), from_file.f_batch(X, U), rtol=1e-13,
                               atol=1e-13)
    assert plant.drake_system().num_continuous_states() == 8
    with pytest.raises(TypeError, match="pass the model file"):
        pickle.dumps(plant)
