"""Loading models for the numeric route: floating bases, discrete plants, bad model elements."""

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import BaseBodyJointType, MultibodyPlant

from systems.errors import ModelElementError, PlantConversionError
from systems.plants import Plant
from tests.plants.conftest import chain_urdf

INERTIAL = ('<inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" '
            'izz="0.1"/></inertial>')
COLLISION = '<collision><geometry><sphere radius="0.1"/></geometry></collision>'


def _robot(body: str) -> str:
    return f'<?xml version="1.0"?>\n<robot name="r">{body}</robot>\n'


def _actuated(joint: str) -> str:
    return (f'<transmission type="SimpleTransmission" name="{joint}_t"><actuator name="{joint}_m"/>'
            f'<joint name="{joint}"/><mechanicalReduction>1</mechanicalReduction></transmission>')


# A free body carrying a wheel on a revolute joint: the free body's 6 dofs + the wheel's.
FLOATING = _robot(
    f'<link name="hull">{INERTIAL}</link><link name="wheel">{INERTIAL}</link>'
    '<joint name="spin" type="continuous"><parent link="hull"/><child link="wheel"/>'
    '<axis xyz="0 0 1"/><limit effort="2"/></joint>' + _actuated("spin"))


def _write(tmp_path, text, name="model.urdf"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_a_floating_base_is_loaded_with_roll_pitch_yaw_states(tmp_path):
    path = _write(tmp_path, FLOATING)
    plant = Plant.from_multibody(path)
    assert plant.route == "numeric" and (plant.n, plant.m) == (14, 1)  # nq = nv = 7
    reference = MultibodyPlant(0.0)  # the same model, built independently with an rpy base
    reference.SetBaseBodyJointType(BaseBodyJointType.kRpyFloatingJoint)
    Parser(reference).AddModels(str(path))
    reference.Finalize()
    assert reference.num_positions() == reference.num_velocities() == 7
    context = reference.CreateDefaultContext()
    rng = np.random.default_rng(3)
    for _ in range(3):
        x = rng.uniform(-0.5, 0.5, 14)  # pitch well inside (-pi/2, pi/2)
        u = rng.uniform(-1.0, 1.0, 1)
        reference.SetPositionsAndVelocities(context, x)
        reference.get_actuation_input_port().FixValue(context, u)
        expected = reference.EvalTimeDerivatives(context).CopyToVector()
        np.testing.assert_allclose(plant.f(x, u), expected, rtol=1e-12, atol=1e-12)
        A, B = plant.jacobians(x, u)
        assert A.shape == (14, 14) and B.shape == (14, 1)


def test_a_quaternion_floating_base_is_refused_naming_the_fix(tmp_path):
    with pytest.raises(ModelElementError, match="SetBaseBodyJointType") as refused:
        Plant.from_multibody(_write(tmp_path, FLOATING), floating_base="refuse")
    assert refused.value.element == "hull"
    quaternion = MultibodyPlant(0.0)  # a plant object cannot be re-parsed
    Parser(quaternion).AddModelsFromString(FLOATING, "urdf")
    quaternion.Finalize()
    with pytest.raises(ModelElementError, match="quaternion floating joints"):
        Plant.from_multibody(quaternion)


def test_a_discrete_plant_object_is_refused_and_its_file_parses_continuous(tmp_path):
    path = _write(tmp_path, chain_urdf(4))
    discrete = MultibodyPlant(0.01)
    Parser(discrete).AddModels(str(path))
    discrete.Finalize()
    with pytest.raises(ModelElementError, match="pass the model file") as refused:
        Plant.from_multibody(discrete)
    assert refused.value.element == "time_step"
    plant = Plant.from_multibody(path)
    assert plant.numeric_field.plant.time_step() == 0.0 and plant.n == 8


@pytest.mark.parametrize("text, element, message", [
    (chain_urdf(2, actuated=()), "actuators", "no actuators"),
    (_robot(f'<link name="a">{INERTIAL}</link><drake:joint name="knee" type="ball">'
            '<parent link="world"/><child link="a"/></drake:joint>'), "knee", "ball joint"),
    (_robot(f'<link name="a">{INERTIAL}{COLLISION}</link><joint name="j" type="continuous">'
            '<parent link="world"/><child link="a"/><axis xyz="0 1 0"/></joint>'
            + _actuated("j")), "a", "add a ground"),
    (_robot('<link name="a"><visual><geometry><mesh filename="package://nowhere/a.obj"/>'
            '</geometry></visual></link>'), "nowhere", "package:// URL does not resolve"),
    ('<robot name="r"><link name="a"></robot>', "model.urdf", "could not parse"),
])
def test_bad_model_elements_are_named_with_their_fix(tmp_path, text, element, message):
    with pytest.raises(ModelElementError, match=message) as refused:
        Plant.from_multibody(_write(tmp_path, text), route="numeric")
    assert element in refused.value.element
    assert isinstance(refused.value, PlantConversionError)


def test_an_unknown_package_url_is_named(tmp_path):
    with pytest.raises(ModelElementError, match="does not resolve"):
        Plant.from_multibody("package://no_such_package/robot.urdf")
