"""What every study that replays its closed loops must show: each replay recorded in the
study's own directory, with frames, big enough to hold a Meshcat page and its recording."""

from pathlib import Path

REPLAY_MIN_BYTES = 1_000_000
"""A standalone Meshcat page with its recording is larger than this; an empty one is not."""


def assert_replays_recorded(result, study_dir: Path, count: int) -> None:
    """``result.animations`` holds ``count`` replays, each a file of ``study_dir`` with frames."""
    assert len(result.animations) == count, [a.caption for a in result.animations]
    for animation in result.animations:
        path = Path(animation.path)
        assert path.parent == study_dir, path
        assert animation.frames > 1 and path.stat().st_size > REPLAY_MIN_BYTES, animation
