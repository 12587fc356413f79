"""Scenes in Meshcat's shapes: a vehicle at each state and heading, a point in state space."""


import numpy as np
import pytest

from diagrams.animation import (
    AnimationOptions,
    PlanarVehicleScene,
    ReplayTrack,
    StateSpaceScene,
    record_animation,
)
from systems.box import Box
from systems.errors import (
    DimensionError,
    ParameterError,
    ParameterTypeError,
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


def test_a_vehicle_moves_to_each_state_and_heading(tmp_path):
    track = ReplayTrack(TIMES, np.vstack([1.0 + 3.0 * TIMES, 1.0 + TIMES, 0.8 * TIMES]))
    result = record_animation(PlanarVehicleScene.for_scots_vehicle(), [track], tmp_path / "v.html",
                              "vehicle", AnimationOptions(frames_per_second=10.0,
                                                          min_duration_s=0.0))
    body = _tracks(result.path)["/drake/tracks/0/body"]
    times, positions = body[".position"]
    states = _frame_states(track, times, result)
    np.testing.assert_allclose(positions[:, :2].T, states[:2], atol=POSITION_TOLERANCE)
    np.testing.assert_allclose(_angle_about(body[".quaternion"][1], 2), states[2],
                               atol=ANGLE_TOLERANCE)
    obstacles = [c for c in _commands(result.path) if c.get("type") == "set_object"
                 and c["path"].startswith("/drake/scene/obstacles/")]
    assert len(obstacles) == 15  # SCOTS v0.2's vehicle example


def test_a_state_space_scene_maps_each_coordinate_onto_the_unit_box(tmp_path):
    states = np.vstack([TIMES, TIMES**2 - 1.0, np.sin(3 * TIMES)])
    track = ReplayTrack(TIMES, states)
    result = record_animation(StateSpaceScene(("a", "b", "c")), [track], tmp_path / "s.html",
                              "state space")
    times, positions = _tracks(result.path)["/drake/tracks/0/ball"][".position"]
    expected = _frame_states(track, times, result)
    lower, upper = states.min(axis=1), states.max(axis=1)
    np.testing.assert_allclose(positions.T, 2 * (expected - lower[:, None])
                               / (upper - lower)[:, None] - 1, atol=POSITION_TOLERANCE)


@pytest.mark.parametrize("make, error, message", [
    (lambda: StateSpaceScene(indices=(0,)), ParameterError, "2 or 3 states"),
    (lambda: PlanarVehicleScene(obstacles=([0, 1],)), ParameterTypeError, "obstacles"),
])
def test_bad_arguments_are_typed_errors_naming_them(make, error, message):
    with pytest.raises(error, match=message):
        make()


@pytest.mark.parametrize("scene, states, message", [
    (PlanarVehicleScene(), np.zeros((2, 41)), "no entry 2"),
    (StateSpaceScene(), np.zeros((2, 41)), "no entry 2"),
])
def test_a_scene_refuses_states_it_cannot_draw(scene, states, message, tmp_path):
    with pytest.raises((DimensionError, ParameterError), match=message):
        record_animation(scene, [ReplayTrack(TIMES, states)], tmp_path / "x.html", "x")


def test_a_tube_scene_draws_its_cells_reference_and_goal():
    from systems.abcd.tube import TubeOptions, build_tube
    from systems.trajopt.reference import Reference

    t = np.linspace(0.0, 1.0, 11)
    states = np.vstack([0 * t, t, np.full_like(t, np.pi / 2)])
    reference = Reference(t, states, np.vstack([0 * t, 1 + 0 * t, 0 * t]),
                          np.vstack([1 + 0 * t, 0 * t]), "zoh")
    tube = build_tube(reference, TubeOptions(eta=[0.05, 0.05, 0.05], radius_cells=[2, 2, 2],
                                             node_spacing=0.1))
    scene = PlanarVehicleScene.for_tube(tube)
    assert len(scene.region_points) == tube.num_cells and scene.reference.shape == (3, 11)
    assert isinstance(scene.target, Box)
