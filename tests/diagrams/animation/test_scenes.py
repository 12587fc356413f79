"""Model scenes: copies of a model stand apart, the acrobot's joints, a scene for each plant."""


import numpy as np
import pytest

from diagrams.animation import (
    MultibodyScene,
    PlanarVehicleScene,
    ReplayTrack,
    StateSpaceScene,
    acrobot_scene,
    cart_pole_scene,
    pendulum_scene,
    record_animation,
    scene_for_plant,
)
from systems.errors import (
    DimensionError,
    ParameterError,
)
from tests.diagrams.animation.meshcat_pages import (
    ANGLE_TOLERANCE,
    POSITION_TOLERANCE,
    TIMES,
)
from tests.diagrams.animation.meshcat_pages import angle_about as _angle_about
from tests.diagrams.animation.meshcat_pages import commands as _commands
from tests.diagrams.animation.meshcat_pages import frame_states as _frame_states
from tests.diagrams.animation.meshcat_pages import tracks as _tracks
from tests.diagrams.animation.meshcat_pages import wrapped as _wrapped


def test_copies_of_a_model_stand_apart_and_each_is_animated(tmp_path):
    tracks = [ReplayTrack(TIMES, np.vstack([np.sin(TIMES) + k, TIMES, 0 * TIMES, 0 * TIMES]))
              for k in range(2)]
    result = record_animation(cart_pole_scene(), tracks, tmp_path / "cp.html", "cart-pole")
    animated = _tracks(result.path)
    for k, name in enumerate(("CartPole", "CartPole_1")):
        times, positions = animated[f"/drake/visualizer/{name}/Cart"][".position"]
        expected = _frame_states(tracks[k], times, result)[0]
        np.testing.assert_allclose(positions[:, 0], expected, atol=POSITION_TOLERANCE)
    offsets = [c for c in _commands(result.path) if c.get("type") == "set_transform"
               and c["path"] == "/drake/visualizer/CartPole_1"]
    translation = np.array(offsets[-1]["matrix"]).reshape(4, 4, order="F")[:3, 3]
    np.testing.assert_allclose(translation, [0.0, 0.0, 1.4])


def test_the_acrobot_urdf_replays_both_joints(tmp_path):
    track = ReplayTrack(TIMES, np.vstack([0.3 * TIMES, -0.5 * TIMES, 0 * TIMES, 0 * TIMES]))
    result = record_animation(acrobot_scene(), [track], tmp_path / "a.html", "acrobot")
    animated = _tracks(result.path)
    _, upper = animated["/drake/visualizer/Acrobot/upper_link"][".quaternion"]
    times, lower = animated["/drake/visualizer/Acrobot/lower_link"][".quaternion"]
    states = _frame_states(track, times, result)
    # the elbow's angle is the lower link's minus the upper link's (both about y)
    np.testing.assert_allclose(np.abs(_wrapped(_angle_about(upper, 1))), np.abs(states[0]),
                               atol=ANGLE_TOLERANCE)
    np.testing.assert_allclose(
        np.abs(_wrapped(_angle_about(lower, 1) - _angle_about(upper, 1))), np.abs(states[1]),
        atol=ANGLE_TOLERANCE)


@pytest.mark.parametrize("make, error, message", [
    (lambda: MultibodyScene(), ParameterError, "exactly one of model"),
    (lambda: MultibodyScene("a.urdf", model_format="mjcf"), ParameterError, "model_format"),
    (lambda: pendulum_scene(-1.0), ParameterError, "pendulum_scene.length"),
])
def test_bad_arguments_are_typed_errors_naming_them(make, error, message):
    with pytest.raises(error, match=message):
        make()


@pytest.mark.parametrize("scene, states, message", [
    (cart_pole_scene(), np.zeros((1, 41)), "cannot set its 2 positions"),
    (MultibodyScene("/nonexistent/model.urdf"), np.zeros((2, 41)), "could not parse"),
])
def test_a_scene_refuses_states_it_cannot_draw(scene, states, message, tmp_path):
    with pytest.raises((DimensionError, ParameterError), match=message):
        record_animation(scene, [ReplayTrack(TIMES, states)], tmp_path / "x.html", "x")


def test_scene_for_plant_draws_each_plant_with_its_own_scene():
    from systems.plants import Nonlinear3D, Pendulum, PendulumParameters, Unicycle
    from systems.plants.cart_pole import cartpole
    from systems.plants.scots_vehicle import ScotsVehicle

    assert "arm 0.7 m" in scene_for_plant(Pendulum(PendulumParameters(length=0.7))).description
    assert scene_for_plant(cartpole()).model.endswith("cart_pole.sdf")
    assert len(scene_for_plant(ScotsVehicle()).obstacles) == 15
    assert isinstance(scene_for_plant(Unicycle()), PlanarVehicleScene)
    three = scene_for_plant(Nonlinear3D())
    assert isinstance(three, StateSpaceScene) and three.indices == (0, 1, 2)
