"""Reading a recorded Meshcat page back: its commands, its animation tracks, their angles.

No browser: each file is decoded here the way Meshcat's page does it (the
commands are msgpack blobs in base64 ``data:`` URLs), so that the tests check
the recorded poses against the tracks independently of the recorder.
"""

import base64
import re

import msgpack
import numpy as np

from diagrams.animation import ReplayTrack

ANGLE_TOLERANCE = 1e-9  # poses are sent as doubles
POSITION_TOLERANCE = 1e-9
TIMES = np.linspace(0.0, 2.0, 41)


def commands(path):
    """Every Meshcat command embedded in a StaticHtml page, decoded."""
    page = path.read_text()
    blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", page)
    return [msgpack.unpackb(base64.b64decode(b), raw=False, strict_map_key=False) for b in blobs]


def tracks(path) -> dict[str, dict[str, tuple[np.ndarray, np.ndarray]]]:
    """path -> {".position" / ".quaternion": (times [s], values (K, 3 or 4))} of the animation."""
    animations = [c for c in commands(path) if c.get("type") == "set_animation"]
    assert len(animations) == 1
    tracks = {}
    for entry in animations[0]["animations"]:
        clip = entry["clip"]
        tracks[entry["path"]] = {
            track["name"]: (np.array([k["time"] for k in track["keys"]]) / clip["fps"],
                            np.array([k["value"] for k in track["keys"]], dtype=float))
            for track in clip["tracks"]}
    return tracks


def angle_about(quaternions: np.ndarray, axis: int) -> np.ndarray:
    """Rotation angle of three.js quaternions (x, y, z, w) about one coordinate axis."""
    return 2.0 * np.arctan2(quaternions[:, axis], quaternions[:, 3])


def wrapped(a):
    return np.angle(np.exp(1j * np.asarray(a)))


def frame_states(track: ReplayTrack, recorded: np.ndarray, result) -> np.ndarray:
    simulated = np.minimum(track.times[0] + result.playback_speed * recorded, track.times[-1])
    return track.state_at(simulated)
