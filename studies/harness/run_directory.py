"""Where one main-job run writes: a fresh directory per run, marked until the run is complete.

``python -m studies --out results`` writes everything of one run into
``results/run-<UTC time>/`` and nowhere else:

- the directory is new (never an earlier run's), so its files are all of this
  run: its report can only describe the results beside it;
- while the run goes on, and for ever if it is interrupted or crashes, the
  directory holds ``INCOMPLETE`` (what was planned, when, by which process);
- when every study has run and the report and ``run.json`` are written, ``INCOMPLETE``
  is removed and then ``results/latest`` (a symbolic link) is switched atomically to this
  run; a run that fails to write its results keeps ``INCOMPLETE``, which says so;
- every file is written whole or not at all (studies/harness/files.py);
- the directory is identified by its device and inode when it is made
  (:func:`directory_identity`): a run directory removed or replaced during the run is
  noticed (:func:`check_run_directory`) before the report is written and before
  ``latest`` is switched, and the run fails instead of publishing a stranger directory.

Earlier runs are never modified; delete them when they are no longer needed.
"""

from __future__ import annotations

import contextlib
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

from studies.harness.files import ResultsWriteError, write_atomic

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
        except OSError as error:  # a full disk, a directory made read-only since the check
            raise ResultsWriteError(path, error.strerror or str(error)) from None
        marker = {**plan, "pid": os.getpid(), "started_utc": stamp,
                  "state": "running (or killed, if no process has this pid)"}
        write_atomic(path / MARKER, json.dumps(marker, indent=2) + "\n")
        return path
    raise OutDirectoryError(f"--out {out}: could not create a fresh run directory")


@dataclass(frozen=True)
class DirectoryIdentity:
    """A directory's device and inode, and an open descriptor of it that keeps that inode
    from being reused while the run goes on (a directory made again at the same path could
    otherwise get the same number). ``close`` when the run ends."""

    device: int
    inode: int
    descriptor: int

    def close(self) -> None:
        with contextlib.suppress(OSError):
            os.close(self.descriptor)


def directory_identity(path: Path) -> DirectoryIdentity:
    """The identity of the directory ``path`` now: what :func:`check_run_directory` compares."""
    descriptor = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    status = os.fstat(descriptor)
    return DirectoryIdentity(status.st_dev, status.st_ino, descriptor)


def check_run_directory(run_dir: Path, identity: DirectoryIdentity) -> None:
    """ResultsWriteError unless ``run_dir`` is still the directory of ``identity``."""
    try:
        status = os.stat(run_dir)
        same = (status.st_dev, status.st_ino) == (identity.device, identity.inode) and \
            os.fstat(identity.descriptor).st_nlink > 0
    except OSError:
        same = False
    if not same:
        raise ResultsWriteError(run_dir, "the run directory was removed or replaced during "
                                "the run; its results are lost and nothing is published")


def mark_incomplete(run_dir: Path, reason: str) -> None:
    """Keep the marker and say why the run stopped (ResultsWriteError if it cannot)."""
    path = run_dir / MARKER
    try:
        marker = json.loads(path.read_text())
    except (OSError, ValueError):  # missing, or unreadable: the reason is what matters
        marker = {}
    marker["state"] = reason
    write_atomic(path, json.dumps(marker, indent=2) + "\n")


def mark_complete(run_dir: Path, identity: DirectoryIdentity | None = None) -> Path:
    """Remove the marker and point ``<out>/latest`` at ``run_dir``; returns the link.

    With ``identity``, first checks that ``run_dir`` is still the directory made for the
    run (ResultsWriteError otherwise). OSError if the link cannot be made.
    """
    if identity is not None:
        check_run_directory(run_dir, identity)
    (run_dir / MARKER).unlink(missing_ok=True)
    link = run_dir.parent / LATEST
    temporary = run_dir.parent / f".{LATEST}-{os.getpid()}"
    temporary.unlink(missing_ok=True)
    temporary.symlink_to(run_dir.name, target_is_directory=True)
    os.replace(temporary, link)  # atomic: readers see the old run or the new one
    return link


def is_complete(run_dir: Path) -> bool:
    return run_dir.is_dir() and not (run_dir / MARKER).exists()
