"""Meshcat replays of the studies' closed loops, for the report (which links them).

Studies that hold their runs record them with ``diagrams.animation.animate_runs``
through :func:`record_safely`, which appends the result to ``StudyResult.animations``
(chapter 3 does). A study that keeps its closed loops only on disk replays them once
its work is done through :func:`record_replays` (chapter 4 does, from its saved
controllers: studies/chapter4/animations.py).

An animation that cannot be recorded because Meshcat cannot start
(``VisualizerStartError``: no free port) is a note in the result; any other
error in a replay is a failed check, since it is a bug.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from systems.errors import VisualizerStartError

_log = logging.getLogger(__name__)

def record_safely(result, record: Callable[[], object]) -> None:
    """``result.animations.append(record())``; a Meshcat that cannot start is a note."""
    try:
        result.animations.append(record())
    except VisualizerStartError as error:
        _log.warning("animation not recorded: %s", error)
        result.notes.append(f"An animation was not recorded: {error}")


def record_replays(name: str, result, config, recorder: Callable[[object, object], None]) -> None:
    """``recorder(result, config)``: the replays of study ``name`` recorded into ``result``."""
    try:
        recorder(result, config)
    except VisualizerStartError as error:
        _log.warning("%s: animations not recorded: %s", name, error)
        result.notes.append(f"Animations were not recorded: {error}")
    except Exception as error:  # a bug in the replay: flag it, keep the study's own results
        _log.exception("%s: recording the animations failed", name)
        result.check("animations of the closed loops recorded", False,
                     f"{type(error).__name__}: {error}")
