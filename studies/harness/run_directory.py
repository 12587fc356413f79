"""Where one main-job run writes: a fresh directory per run, marked until the run is complete.

``python -m studies --out results`` writes everything of one run into
``results/run-<UTC time>/`` and nowhere else:

- the directory is new (never an earlier run's), so its files are all of this
  run: its report can only describe the results beside it;
- while the run goes on, and for ever if it is interrupted or crashes, the
  directory holds ``INCOMPLETE`` (what was planned, when, by which process);
- when every study has run, ``INCOMPLETE`` is removed and ``results/latest``
  (a symbolic link) is switched atomically to this run.

Earlier runs are never modified; delete them when they are no longer needed.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

MARKER = "INCOMPLETE"
LATEST = "latest"
PREFIX = "run-"


class OutDirectoryError(ValueError):
    """``--out`` cannot hold a run (a file, under a file, not writable)."""


def check_out_directory(out: Path) -> Path:
    """``out`` made absolute and created if needed; OutDirectoryError says why it cannot be."""
    out = Path(out).expanduser().absolute()
    if out.exists() and not out.is_dir():
        raise OutDirectoryError(f"--out {out} is a file, not a directory; give a directory "
                                "(it is created if missing)")
    for parent in out.parents:
        if parent.exists() and not parent.is_dir():
            raise OutDirectoryError(f"--out {out} lies under {parent}, which is a file; give "
                                    "a directory path")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".write-test-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as error:
        raise OutDirectoryError(f"cannot write to --out {out}: {error.strerror or error}; "
                                "choose a writable directory") from None
    return out


def create_run_directory(out: Path, plan: dict) -> Path:
    """A new ``run-<time>`` directory under ``out`` holding the INCOMPLETE marker."""
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    for attempt in range(1000):
        path = out / (f"{PREFIX}{stamp}" + (f"-{attempt}" if attempt else ""))
        try:
            path.mkdir()
        except FileExistsError:
            continue
        marker = {**plan, "pid": os.getpid(), "started_utc": stamp,
                  "state": "running (or interrupted, if no process has this pid)"}
        (path / MARKER).write_text(json.dumps(marker, indent=2) + "\n")
        return path
    raise OutDirectoryError(f"--out {out}: could not create a fresh run directory")


def mark_incomplete(run_dir: Path, reason: str) -> None:
    """Keep the marker and say why the run stopped."""
    path = run_dir / MARKER
    marker = json.loads(path.read_text()) if path.exists() else {}
    marker["state"] = reason
    path.write_text(json.dumps(marker, indent=2) + "\n")


def mark_complete(run_dir: Path) -> Path:
    """Remove the marker and point ``<out>/latest`` at ``run_dir``; returns the link."""
    (run_dir / MARKER).unlink(missing_ok=True)
    link = run_dir.parent / LATEST
    temporary = run_dir.parent / f".{LATEST}-{os.getpid()}"
    temporary.unlink(missing_ok=True)
    temporary.symlink_to(run_dir.name, target_is_directory=True)
    os.replace(temporary, link)  # atomic: readers see the old run or the new one
    return link


def is_complete(run_dir: Path) -> bool:
    return run_dir.is_dir() and not (run_dir / MARKER).exists()
