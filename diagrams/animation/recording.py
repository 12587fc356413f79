r"""Replays of closed-loop runs in Drake's Meshcat, recorded to standalone HTML files.

A run is a :class:`ReplayTrack`: logged times t_k and states x(t_k), e.g. a
``RunRecord`` that ``run_monte_carlo`` kept (``ReplayTrack.from_record``).
:func:`record_animation` draws a *scene* (diagrams/animation/scenes.py: the
plant's own geometry through MultibodyPlant + SceneGraph + MeshcatVisualizer,
or a body moving over obstacles, or a point in state space) and records one
frame every 1 / fps seconds of animation time,

.. math::

    r_f = f / \mathrm{fps}, \qquad t_f = t_{start} + s\, r_f, \qquad
    x_f = \text{linear interpolation of } x(t_k) \text{ at } t_f ,

with s the playback speed (simulated seconds per second of animation; a track
that ended holds its last state). The recording goes to Meshcat's animation
(``time_in_recording``) and is written with ``Meshcat.StaticHtml()``: one HTML
file (Meshcat's JavaScript inlined) that plays offline in any browser,
with a caption overlaid. Nothing is sent anywhere: Meshcat serves on localhost
inside this process.

Meshcat runs a server thread. A later fork (a Monte-Carlo pool asked to start
with "fork") must not see it, so :func:`meshcat_session` opens one Meshcat for
a block (nested blocks share it; its port is the first free one from 7000) and
closes it at the end, which stops the thread. :func:`record_animation` outside a session opens one
for itself.
"""

from __future__ import annotations

import gc
import html
import logging
import math
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from diagrams.monte_carlo.records import STATE_SIGNAL, RunRecord
from systems.errors import DimensionError, ParameterError, VisualizerStartError
from systems.validation import (
    finite_array,
    instance_of,
    nonnegative_real,
    positive_integer,
    positive_real,
)

_log = logging.getLogger(__name__)

TRACK_COLORS = ((0.85, 0.15, 0.1), (0.1, 0.45, 0.85), (0.1, 0.6, 0.25), (0.9, 0.6, 0.0),
                (0.55, 0.25, 0.7), (0.2, 0.7, 0.7))
"""RGB of tracks 0, 1, ... (cycled) where a scene colours them itself."""

LOOP_REPETITIONS = 1000
"""The animation repeats (a viewer can pause and scrub it in Meshcat's Animations menu)."""


@dataclass(frozen=True)
class AnimationOptions:
    """How a run becomes an animation.

    Attributes
    ----------
    frames_per_second : float
        Frames per second of animation time (Meshcat interpolates between them).
    playback_speed : float
        Simulated seconds per second of animation: 1 is real time, 0.25 a
        four-times slow motion.
    min_duration_s : float
        A replay that would last less is slowed down to last this long (a
        run of T < min_duration_s simulated seconds plays at speed
        T / min_duration_s); 0 keeps ``playback_speed``.
    max_frames : int
        Upper bound on frames; a longer replay is recorded at a lower frame rate
        (logged, and reported in :attr:`Animation.frames_per_second`).
    loop : bool
        Repeat the animation when it ends.
    """

    frames_per_second: float = 30.0
    playback_speed: float = 1.0
    min_duration_s: float = 4.0
    max_frames: int = 1800
    loop: bool = True

    def __post_init__(self):
        positive_real(self.frames_per_second, "AnimationOptions.frames_per_second")
        positive_real(self.playback_speed, "AnimationOptions.playback_speed")
        nonnegative_real(self.min_duration_s, "AnimationOptions.min_duration_s")
        positive_integer(self.max_frames, "AnimationOptions.max_frames")
        instance_of(self.loop, "AnimationOptions.loop", bool)


@dataclass(frozen=True, eq=False)
class ReplayTrack:
    """One run to replay: times (K,), strictly increasing, and states (n, K) at them."""

    times: np.ndarray
    states: np.ndarray
    label: str = ""

    def __post_init__(self):
        times = finite_array(self.times, "ReplayTrack.times", shape=(None,))
        states = finite_array(self.states, "ReplayTrack.states", shape=(None, times.size))
        if times.size < 1:
            raise DimensionError("ReplayTrack.times is empty: a track needs at least one state")
        if np.any(np.diff(times) <= 0):
            raise ParameterError("ReplayTrack.times must be strictly increasing; sort the log "
                                 "or drop repeated times")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "states", states)
        instance_of(self.label, "ReplayTrack.label", str)

    @classmethod
    def from_record(cls, record: RunRecord, label: str = "") -> ReplayTrack:
        """The logged state of a Monte-Carlo run (``MonteCarloResult.trajectories[i]``)."""
        instance_of(record, "record", RunRecord)
        if STATE_SIGNAL not in record.signals:
            raise ParameterError(f"record of run {record.index} logged no {STATE_SIGNAL!r} "
                                 f"signal (it has {sorted(record.signals)}); keep trajectories "
                                 "with MonteCarloOptions.keep_trajectories")
        signal = record.signals[STATE_SIGNAL]
        times, keep = np.unique(signal.times, return_index=True)  # a step logged twice
        return cls(times, np.asarray(signal.values)[:, keep], label)

    @property
    def num_states(self) -> int:
        return int(self.states.shape[0])

    def state_at(self, t: np.ndarray) -> np.ndarray:
        """States (n, F) at times t (F,): linear interpolation, the ends held outside."""
        return np.vstack([np.interp(t, self.times, row) for row in self.states])


@dataclass(frozen=True, eq=False)
class Frames:
    """What a scene records: the frames' animation times and each track's states at them."""

    recording_times: np.ndarray
    """(F,) r_f = f / fps."""
    simulated_times: np.ndarray
    """(F,) t_f = t_start + playback_speed * r_f."""
    states: tuple[np.ndarray, ...]
    """One (n, F) array per track."""
    labels: tuple[str, ...]
    frames_per_second: float
    playback_speed: float
    """Simulated seconds per second of animation."""

    @property
    def count(self) -> int:
        return int(self.recording_times.size)


class Scene(Protocol):
    """Draws a plant in Meshcat and records frames into its animation."""

    description: str
    """One line on what is drawn (shown under the caption)."""

    def record(self, meshcat, frames: Frames) -> tuple[str, ...]:
        """Draw the static objects, start Meshcat's recording, record every frame.

        Returns one legend line per track (e.g. its colour or its offset).
        """
        ...


@dataclass(frozen=True)
class Animation:
    """A recorded animation file and what it holds."""

    path: Path
    caption: str
    frames: int
    frames_per_second: float
    playback_speed: float
    simulated_interval: tuple[float, float]
    labels: tuple[str, ...] = field(default_factory=tuple)
    size_bytes: int = 0

    def describe(self) -> str:
        t0, t1 = self.simulated_interval
        speed = "real time" if self.playback_speed == 1.0 else \
            f"{self.playback_speed:.3g}x real time"
        return (f"{self.frames} frames at {self.frames_per_second:g} fps, t = {t0:.3g} to "
                f"{t1:.3g} s, {speed}")


_open: list = []
"""The Meshcat of the open session (at most one) and the nesting depth."""


@contextmanager
def meshcat_session() -> Iterator[object]:
    """This process's one Meshcat for the block (nested blocks share it).

    It listens on localhost only, on the first free port from 7000 (Drake's
    port search, 7000-7099), and is closed when the outermost block ends,
    which stops its server thread.

    Raises
    ------
    VisualizerStartError
        Meshcat could not start (e.g. no free port in 7000-7099).
    """
    if _open:
        _open[1] += 1
        try:
            yield _open[0]
        finally:
            _open[1] -= 1
        return
    from pydrake.geometry import Meshcat, MeshcatParams

    drake_log = logging.getLogger("drake")
    level = drake_log.level
    drake_log.setLevel(logging.WARNING)  # Drake logs every Meshcat's URL at INFO
    try:
        meshcat = Meshcat(MeshcatParams(host="localhost", show_stats_plot=False))
    except RuntimeError as error:
        raise VisualizerStartError(f"Meshcat could not start on localhost: {error}; free a "
                                   "port in 7000-7099 (another process may hold them)") from None
    finally:
        drake_log.setLevel(level)
    _log.debug("Meshcat for animations at %s", meshcat.web_url())
    _open[:] = [meshcat, 1]
    try:
        yield meshcat
    finally:
        _open.clear()
        del meshcat
        gc.collect()  # the C++ Meshcat, and its server thread, go with the last reference


def record_animation(scene: Scene, tracks: Sequence[ReplayTrack], path, caption: str,
                     options: AnimationOptions = AnimationOptions()) -> Animation:
    """Record ``tracks`` drawn by ``scene`` and write them to the HTML file ``path``.

    Parameters
    ----------
    scene : Scene
        E.g. ``MultibodyScene(CART_POLE_SDF)``, ``pendulum_scene(0.5)``,
        ``PlanarVehicleScene.for_tube(tube)`` (scenes.py and bodies.py beside this module).
    tracks : sequence of ReplayTrack
        One or more runs, replayed together from the earliest start.
    path : str or Path
        The HTML file written (its directory must exist).
    caption : str
        Shown on top of the animation and kept in the returned Animation.
    options : AnimationOptions

    Returns
    -------
    Animation
        The file, its frame count and rate, and the simulated interval.
    """
    tracks = _checked_tracks(tracks)
    instance_of(options, "options", AnimationOptions)
    instance_of(caption, "caption", str)
    path = Path(path)
    if not path.parent.is_dir():
        raise ParameterError(f"record_animation: the directory of {str(path)!r} does not exist; "
                             "create it first")
    frames = _frames(tracks, options)
    with meshcat_session() as meshcat:
        meshcat.Delete()
        meshcat.DeleteRecording()
        legend = scene.record(meshcat, frames)
        recording = meshcat.get_mutable_recording()
        if options.loop:
            recording.set_repetitions(LOOP_REPETITIONS)
        meshcat.PublishRecording()
        page = meshcat.StaticHtml()
        meshcat.Delete()
        meshcat.DeleteRecording()
    animation = Animation(path, caption, frames.count, frames.frames_per_second,
                          frames.playback_speed,
                          (float(frames.simulated_times[0]), float(frames.simulated_times[-1])),
                          frames.labels)
    page = _with_caption(page, caption, scene.description, legend, animation.describe())
    path.write_text(page, encoding="utf-8")
    animation = Animation(**{**animation.__dict__, "size_bytes": path.stat().st_size})
    _log.info("animation %s: %s", path.name, animation.describe())
    return animation


def animate_runs(scene: Scene, records: Sequence[RunRecord], path, caption: str,
                 labels: Sequence[str] = (),
                 options: AnimationOptions = AnimationOptions()) -> Animation:
    """:func:`record_animation` of Monte-Carlo runs (``MonteCarloResult.trajectories``).

    ``labels`` name the runs (default "run <index>").
    """
    if isinstance(records, RunRecord):
        records = [records]
    records = list(records)
    labels = list(labels) or [f"run {r.index}" for r in records]
    if len(labels) != len(records):
        raise DimensionError(f"animate_runs: {len(labels)} labels for {len(records)} records")
    tracks = [ReplayTrack.from_record(r, label) for r, label in zip(records, labels, strict=True)]
    return record_animation(scene, tracks, path, caption, options)


def _checked_tracks(tracks) -> list[ReplayTrack]:
    if isinstance(tracks, ReplayTrack):
        tracks = [tracks]
    tracks = list(tracks)
    if not tracks:
        raise ParameterError("record_animation: no tracks; give at least one ReplayTrack")
    for k, track in enumerate(tracks):
        instance_of(track, f"tracks[{k}]", ReplayTrack)
    sizes = {t.num_states for t in tracks}
    if len(sizes) != 1:
        raise DimensionError(f"record_animation: tracks of different state sizes {sorted(sizes)}")
    return tracks


def _frames(tracks: list[ReplayTrack], options: AnimationOptions) -> Frames:
    start = min(float(t.times[0]) for t in tracks)
    end = max(float(t.times[-1]) for t in tracks)
    speed = options.playback_speed
    if options.min_duration_s > 0 and end > start:
        speed = min(speed, (end - start) / options.min_duration_s)
    duration = (end - start) / speed  # of animation
    fps = options.frames_per_second
    if duration * fps + 1 > options.max_frames:
        fps = (options.max_frames - 1) / duration
        _log.info("animation of %.3g s at %.3g fps would exceed %d frames: recorded at %.3g fps",
                  duration, options.frames_per_second, options.max_frames, fps)
    count = math.ceil(duration * fps - 1e-9) + 1  # the last frame shows the end state
    recording = np.arange(count) / fps
    simulated = np.minimum(start + speed * recording, end)
    return Frames(recording, simulated, tuple(t.state_at(simulated) for t in tracks),
                  tuple(t.label or f"track {k}" for k, t in enumerate(tracks)), fps, speed)


def _with_caption(page: str, caption: str, description: str, legend: Sequence[str],
                  timing: str) -> str:
    """Meshcat's page with a caption box in its top-left corner."""
    lines = [f"<b>{html.escape(caption)}</b>"]
    lines += [html.escape(line) for line in (description, *legend, timing) if line]
    box = ("<div style='position:absolute;top:8px;left:8px;z-index:10;max-width:60%;"
           "background:rgba(255,255,255,0.85);font:13px sans-serif;padding:6px 10px;"
           "border-radius:4px'>" + "<br>".join(lines) + "</div>")
    if "</body>" not in page:
        _log.warning("Meshcat's page has no </body>: the caption is not shown")
        return page
    head, tail = page.rsplit("</body>", 1)
    return head + box + "\n</body>" + tail
