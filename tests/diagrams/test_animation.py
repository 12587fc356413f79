"""Animations: standalone Meshcat HTML files whose recorded frames hold the replayed states.

No browser: each file is decoded here the way Meshcat's page does it (the
commands are msgpack blobs in base64 ``data:`` URLs), and the recorded poses
are checked against the tracks independently of the recorder (quaternions back
to angles, positions against the interpolated states).
"""

import base64
import os
import re
import threading
from dataclasses import replace
from html.parser import HTMLParser

import msgpack
import numpy as np
import pytest

import diagrams.animation as animation
from diagrams.animation import (
    AnimationOptions,
    ReplayTrack,
    animate_runs,
    meshcat_session,
    record_animation,
)
from diagrams.animation_bodies import PlanarVehicleScene, StateSpaceScene
from diagrams.animation_scenes import (
    MultibodyScene,
    acrobot_scene,
    cart_pole_scene,
    pendulum_scene,
    scene_for_plant,
)
from systems.box import Box
from systems.errors import (
    DimensionError,
    ParameterError,
    ParameterTypeError,
    VisualizerStartError,
)

ANGLE_TOLERANCE = 1e-9  # poses are sent as doubles
POSITION_TOLERANCE = 1e-9
TIMES = np.linspace(0.0, 2.0, 41)


def _commands(path):
    """Every Meshcat command embedded in a StaticHtml page, decoded."""
    page = path.read_text()
    blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", page)
    return [msgpack.unpackb(base64.b64decode(b), raw=False, strict_map_key=False) for b in blobs]


def _tracks(path) -> dict[str, dict[str, tuple[np.ndarray, np.ndarray]]]:
    """path -> {".position" / ".quaternion": (times [s], values (K, 3 or 4))} of the animation."""
    animations = [c for c in _commands(path) if c.get("type") == "set_animation"]
    assert len(animations) == 1
    tracks = {}
    for entry in animations[0]["animations"]:
        clip = entry["clip"]
        tracks[entry["path"]] = {
            track["name"]: (np.array([k["time"] for k in track["keys"]]) / clip["fps"],
                            np.array([k["value"] for k in track["keys"]], dtype=float))
            for track in clip["tracks"]}
    return tracks


def _angle_about(quaternions: np.ndarray, axis: int) -> np.ndarray:
    """Rotation angle of three.js quaternions (x, y, z, w) about one coordinate axis."""
    return 2.0 * np.arctan2(quaternions[:, axis], quaternions[:, 3])


def _wrapped(a):
    return np.angle(np.exp(1j * np.asarray(a)))


def _frame_states(track: ReplayTrack, recorded: np.ndarray, result) -> np.ndarray:
    simulated = np.minimum(track.times[0] + result.playback_speed * recorded, track.times[-1])
    return track.state_at(simulated)


def test_a_pendulum_recording_holds_one_frame_per_step_at_the_runs_angles(tmp_path):
    track = ReplayTrack(TIMES, np.vstack([np.pi * TIMES / 2.0, np.full(TIMES.size, np.pi / 2)]))
    result = record_animation(pendulum_scene(0.5), [track], tmp_path / "p.html", "pendulum",
                              AnimationOptions(min_duration_s=0.0))
    times, quaternions = _tracks(result.path)["/drake/visualizer/pendulum/arm"][".quaternion"]
    assert result.frames == times.size == 61  # 2 s at 30 fps, both ends included
    np.testing.assert_allclose(np.diff(times), 1.0 / 30.0, atol=1e-12)
    expected = _frame_states(track, times, result)[0]
    assert np.max(np.abs(_wrapped(_angle_about(quaternions, 1) - expected))) <= ANGLE_TOLERANCE


def test_a_closed_loop_run_from_monte_carlo_replays_to_its_final_state(tmp_path):
    from diagrams.closed_loop import TrackingClosedLoopFactory, TrackingJudge
    from diagrams.executors import InProcessExecutor
    from diagrams.initial_states import samples_around_reference
    from diagrams.monte_carlo import MonteCarloOptions, run_monte_carlo
    from systems.lqr import TwoStageTrackerOptions, design_two_stage_tracker
    from systems.plants import Pendulum
    from systems.trajopt import CollocationOptions, solve_trajectory
    from systems.trajopt.catalog import pendulum_swing_up

    plant = Pendulum()
    reference = solve_trajectory(replace(pendulum_swing_up(), final_input=np.zeros(1)),
                                 CollocationOptions())
    tracker = design_two_stage_tracker(plant, reference, TwoStageTrackerOptions(
        Q=np.diag([10.0, 1.0]), R=np.array([[20.0]])))
    samples = samples_around_reference(reference, 0.3, 2, np.random.default_rng(3),
                                       reference.t_f + 1.0)
    outcome = run_monte_carlo(TrackingClosedLoopFactory(plant=plant, tracker=tracker),
                              TrackingJudge.for_tracker(tracker, 1e-2), samples,
                              MonteCarloOptions(keep_trajectories=2), executor=InProcessExecutor())
    result = animate_runs(scene_for_plant(plant), outcome.trajectories, tmp_path / "loop.html",
                          "tracker", ["first", "second"])
    tracks = _tracks(result.path)
    for k, name in enumerate(("pendulum", "pendulum_1")):
        times, quaternions = tracks[f"/drake/visualizer/{name}/arm"][".quaternion"]
        final = outcome.trajectories[k].final_state[0]
        assert abs(_wrapped(_angle_about(quaternions[-1:], 1)[0] - final)) <= ANGLE_TOLERANCE
        assert times[-1] == pytest.approx(result.frames / result.frames_per_second
                                          - 1.0 / result.frames_per_second)
    assert result.labels == ("first", "second") and result.size_bytes > 1_000_000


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


def test_the_file_is_a_standalone_page_with_the_caption(tmp_path):
    result = record_animation(pendulum_scene(), [ReplayTrack(TIMES, np.zeros((2, TIMES.size)))],
                              tmp_path / "page.html", "swing-up <&> tracker")
    page = result.path.read_text()

    class Tags(HTMLParser):
        def __init__(self):
            super().__init__()
            self.opened, self.sources = [], []

        def handle_starttag(self, tag, attrs):
            self.opened.append(tag)
            self.sources += [value for name, value in attrs if name == "src"]

    tags = Tags()
    tags.feed(page)
    assert page.lstrip().lower().startswith("<!doctype html") and page.rstrip().endswith("</html>")
    assert "script" in tags.opened and not [s for s in tags.sources if "://" in s]  # offline
    assert "<b>swing-up &lt;&amp;&gt; tracker</b>" in page
    assert result.size_bytes == os.path.getsize(result.path)


def test_consecutive_recordings_keep_nothing_of_each_other(tmp_path):
    with meshcat_session():
        first = record_animation(cart_pole_scene(), [ReplayTrack(TIMES, np.zeros((4, 41)))],
                                 tmp_path / "1.html", "one")
        second = record_animation(pendulum_scene(), [ReplayTrack(TIMES, np.zeros((2, 41)))],
                                  tmp_path / "2.html", "two")
    assert all("CartPole" in p for p in _tracks(first.path))
    assert all("pendulum" in p for p in _tracks(second.path))
    assert not [c for c in _commands(second.path) if "CartPole" in c.get("path", "")]


def test_a_long_run_is_recorded_at_a_lower_rate_and_a_short_one_slowed(tmp_path):
    long = ReplayTrack(np.linspace(0.0, 100.0, 11), np.zeros((2, 11)))
    result = record_animation(pendulum_scene(), [long], tmp_path / "long.html", "long",
                              AnimationOptions(max_frames=201))
    assert result.frames == 201 and result.frames_per_second == pytest.approx(2.0)
    short = ReplayTrack(np.linspace(0.0, 0.95, 20), np.zeros((2, 20)))
    result = record_animation(pendulum_scene(), [short], tmp_path / "short.html", "short")
    assert result.playback_speed == pytest.approx(0.95 / 4.0) and result.frames == 121
    assert f"{0.95 / 4.0:.3g}x real time" in result.describe()


def test_one_meshcat_per_session_and_its_thread_stops_after_it(tmp_path):
    before = threading.active_count(), _os_threads()
    with meshcat_session() as outer:
        with meshcat_session() as inner:
            assert inner is outer and outer.port() >= 7000
        del inner, outer
    assert (threading.active_count(), _os_threads()) == before
    # a recording's replay diagram (its MeshcatVisualizer holds the Meshcat) goes with it too
    record_animation(cart_pole_scene(), [ReplayTrack(TIMES, np.zeros((4, 41)))],
                     tmp_path / "x.html", "x")
    assert (threading.active_count(), _os_threads()) == before


def _os_threads() -> int:
    return len(os.listdir("/proc/self/task"))


def test_a_meshcat_that_cannot_start_is_a_typed_error(monkeypatch, tmp_path):
    import pydrake.geometry

    def refuse(params):
        raise RuntimeError("Meshcat failed to open a websocket port")

    monkeypatch.setattr(pydrake.geometry, "Meshcat", refuse)
    with pytest.raises(VisualizerStartError, match="free a port"):
        record_animation(pendulum_scene(), [ReplayTrack(TIMES, np.zeros((2, 41)))],
                         tmp_path / "x.html", "x")
    assert not animation._open


@pytest.mark.parametrize("make, error, message", [
    (lambda: ReplayTrack([0.0, 0.0], np.zeros((2, 2))), ParameterError, "strictly increasing"),
    (lambda: ReplayTrack([0.0, 1.0], np.zeros((2, 3))), DimensionError, "ReplayTrack.states"),
    (lambda: ReplayTrack([0.0, np.nan], np.zeros((2, 2))), ParameterError, "NaN"),
    (lambda: AnimationOptions(frames_per_second=0.0), ParameterError, "frames_per_second"),
    (lambda: AnimationOptions(max_frames=2.5), ParameterTypeError, "max_frames"),
    (lambda: MultibodyScene(), ParameterError, "exactly one of model"),
    (lambda: MultibodyScene("a.urdf", model_format="mjcf"), ParameterError, "model_format"),
    (lambda: pendulum_scene(-1.0), ParameterError, "pendulum_scene.length"),
    (lambda: StateSpaceScene(indices=(0,)), ParameterError, "2 or 3 states"),
    (lambda: PlanarVehicleScene(obstacles=([0, 1],)), ParameterTypeError, "obstacles"),
])
def test_bad_arguments_are_typed_errors_naming_them(make, error, message):
    with pytest.raises(error, match=message):
        make()


@pytest.mark.parametrize("scene, states, message", [
    (cart_pole_scene(), np.zeros((1, 41)), "cannot set its 2 positions"),
    (PlanarVehicleScene(), np.zeros((2, 41)), "no entry 2"),
    (StateSpaceScene(), np.zeros((2, 41)), "no entry 2"),
    (MultibodyScene("/nonexistent/model.urdf"), np.zeros((2, 41)), "could not parse"),
])
def test_a_scene_refuses_states_it_cannot_draw(scene, states, message, tmp_path):
    with pytest.raises((DimensionError, ParameterError), match=message):
        record_animation(scene, [ReplayTrack(TIMES, states)], tmp_path / "x.html", "x")


def test_record_animation_refuses_a_missing_directory_and_no_tracks(tmp_path):
    track = ReplayTrack(TIMES, np.zeros((2, 41)))
    with pytest.raises(ParameterError, match="does not exist"):
        record_animation(pendulum_scene(), [track], tmp_path / "no" / "x.html", "x")
    with pytest.raises(ParameterError, match="no tracks"):
        record_animation(pendulum_scene(), [], tmp_path / "x.html", "x")
    with pytest.raises(DimensionError, match="different state sizes"):
        record_animation(pendulum_scene(), [track, ReplayTrack(TIMES, np.zeros((3, 41)))],
                         tmp_path / "x.html", "x")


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


def test_the_readme_example_records_both_runs(capsys):
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    example = re.search(r"<!-- readme-example: animation -->\s*```python\n(.*?)```", text, re.S)
    namespace: dict = {}
    exec(compile(example.group(1), "README.md", "exec"), namespace)
    replay = namespace["replay"]
    assert replay.labels == ("run 0", "run 1") and replay.frames > 100
    assert set(_tracks(replay.path)) >= {"/drake/visualizer/pendulum/arm",
                                         "/drake/visualizer/pendulum_1/arm"}
    assert "30 fps" in capsys.readouterr().out
