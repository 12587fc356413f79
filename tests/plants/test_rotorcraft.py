"""The quadrotor model file: its rotors, its MultibodyPlant + Propeller diagram, and both Plants."""

import numpy as np
import pytest

from systems.errors import ModelElementError
from systems.plants.models import model_path
from systems.plants.rotorcraft import (
    MOMENT_RATIO,
    hover_command,
    quadrotor_from_model,
    quadrotor_multibody,
    quadrotor_multibody_plant,
    quadrotor_parameters,
)


@pytest.fixture(scope="module")
def model():
    return quadrotor_multibody()


def _derivatives(model, x, u):
    diagram, plant, _, _ = model
    context = diagram.CreateDefaultContext()
    plant.SetPositionsAndVelocities(plant.GetMyContextFromRoot(context), x)
    diagram.get_input_port(0).FixValue(context, u)
    return diagram.EvalTimeDerivatives(context).get_vector().CopyToVector()


def test_the_file_has_a_floating_base_read_as_roll_pitch_yaw_and_four_rotors(model):
    _, plant, _, thrusters = model
    assert (plant.num_positions(), plant.num_velocities(), plant.num_actuators()) == (6, 6, 0)
    assert [t.moment_ratio for t in thrusters] == [MOMENT_RATIO, -MOMENT_RATIO] * 2
    mass, arm, inertia = quadrotor_parameters()
    assert (mass, arm) == (0.775, pytest.approx(0.15))
    assert np.allclose(np.diag(inertia), [0.0015, 0.0025, 0.0035])
    assert hover_command() == pytest.approx(0.775 * 9.81 / 4)


def test_the_rigid_body_plant_is_drakes_multibody_plant_with_propellers(model):
    """Independent: Drake's Propeller + MultibodyPlant against our rigid-body equations."""
    plant = quadrotor_multibody_plant()
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = rng.normal(size=12) * 0.5
        u = rng.uniform(0.0, 4.0, 4)
        assert np.allclose(plant.f(x, u), _derivatives(model, x, u), atol=1e-10)


def test_quadrotor_plant_from_the_file_agrees_with_the_multibody_model(model):
    """QuadrotorPlant(m, L, I) state (p, rpy, p', rpy') against the file's MultibodyPlant."""
    _, plant, _, _ = model
    ours = quadrotor_from_model()
    rng = np.random.default_rng(4)
    context = plant.CreateDefaultContext()
    for _ in range(3):
        q, v, u = rng.normal(size=6) * 0.3, rng.normal(size=6), rng.uniform(0.0, 4.0, 4)
        plant.SetPositionsAndVelocities(context, np.r_[q, v])
        rpy_dot = plant.MapVelocityToQDot(context, v)[:3]
        f = ours.f(np.r_[q[3:], q[:3], v[3:], rpy_dot], u)
        drake = _derivatives(model, np.r_[q, v], u)
        assert np.allclose(f[:6], np.r_[v[3:], rpy_dot], atol=1e-12)
        assert np.allclose(f[6:9], drake[9:12], atol=1e-10)


def test_a_model_without_the_rotor_frames_is_refused_naming_them(tmp_path):
    text = model_path("quadrotor.urdf").read_text()
    start = text.index('  <link name="rotor4">')
    end = text.index("</joint>", text.index('<joint name="rotor4_mount"')) + len("</joint>")
    path = tmp_path / "three_rotors.urdf"
    path.write_text(text[:start] + text[end:])
    with pytest.raises(ModelElementError, match="rotor4"):
        quadrotor_multibody(path)
