"""Recording replays: one frame per step at the runs' states, a standalone page, one Meshcat.

The pages are read back with meshcat_pages.py, independently of the recorder.
"""

import os
import threading
from dataclasses import replace
from html.parser import HTMLParser

import numpy as np
import pytest

import diagrams.animation.recording as recording
from diagrams.animation import (
    AnimationOptions,
    ReplayTrack,
    animate_runs,
    cart_pole_scene,
    meshcat_session,
    pendulum_scene,
    record_animation,
    scene_for_plant,
)
from systems.errors import (
    DimensionError,
    ParameterError,
    ParameterTypeError,
    VisualizerStartError,
)
from tests.diagrams.animation.meshcat_pages import (
    ANGLE_TOLERANCE,
    TIMES,
)
from tests.diagrams.animation.meshcat_pages import angle_about as _angle_about
from tests.diagrams.animation.meshcat_pages import commands as _commands
from tests.diagrams.animation.meshcat_pages import frame_states as _frame_states
from tests.diagrams.animation.meshcat_pages import tracks as _tracks
from tests.diagrams.animation.meshcat_pages import wrapped as _wrapped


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
    from diagrams.closed_loop import TrackingClosedLoopFactory
    from diagrams.initial_states import samples_around_reference
    from diagrams.monte_carlo import MonteCarloOptions, run_monte_carlo
    from diagrams.tracking_judge import TrackingJudge
    from systems.executors import InProcessExecutor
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
    assert not recording._open


@pytest.mark.parametrize("make, error, message", [
    (lambda: ReplayTrack([0.0, 0.0], np.zeros((2, 2))), ParameterError, "strictly increasing"),
    (lambda: ReplayTrack([0.0, 1.0], np.zeros((2, 3))), DimensionError, "ReplayTrack.states"),
    (lambda: ReplayTrack([0.0, np.nan], np.zeros((2, 2))), ParameterError, "NaN"),
    (lambda: AnimationOptions(frames_per_second=0.0), ParameterError, "frames_per_second"),
    (lambda: AnimationOptions(max_frames=2.5), ParameterTypeError, "max_frames"),
])
def test_bad_arguments_are_typed_errors_naming_them(make, error, message):
    with pytest.raises(error, match=message):
        make()


def test_record_animation_refuses_a_missing_directory_and_no_tracks(tmp_path):
    track = ReplayTrack(TIMES, np.zeros((2, 41)))
    with pytest.raises(ParameterError, match="does not exist"):
        record_animation(pendulum_scene(), [track], tmp_path / "no" / "x.html", "x")
    with pytest.raises(ParameterError, match="no tracks"):
        record_animation(pendulum_scene(), [], tmp_path / "x.html", "x")
    with pytest.raises(DimensionError, match="different state sizes"):
        record_animation(pendulum_scene(), [track, ReplayTrack(TIMES, np.zeros((3, 41)))],
                         tmp_path / "x.html", "x")
