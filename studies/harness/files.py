"""Writing a run's files whole or not at all, and what a failed write is.

Every file the harness writes into a run (``report.md``, ``report.html``, ``run.json``,
the ``INCOMPLETE`` marker, each study's ``summary.json``) goes through
:func:`write_atomic`: the content is written to a temporary file beside the target and
renamed over it (``os.replace``), so a reader (or a crash, a full disk, a file-size limit)
sees the old file or the new one, never a truncated one. A write that fails becomes a
:class:`ResultsWriteError` naming the file; the command lines print it as one line and
exit with ``WRITE_FAILED_EXIT``.
"""

from __future__ import annotations

import contextlib
import errno
import os
from pathlib import Path

from systems.errors import ToolkitError

WRITE_FAILED_EXIT = 3
"""Exit status of a run whose results could not be written (disk full, file-size limit,
read-only or vanished run directory); distinct from 1, a study that failed a check."""

WRITE_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS})
"""errno values that mean "the results cannot be written here" wherever they are raised."""


class ResultsWriteError(ToolkitError, RuntimeError):
    """A file of the run could not be written; ``path`` names it, ``reason`` says why."""

    def __init__(self, path: Path | str, reason: str):
        super().__init__(f"could not write the results: {path}: {reason}")
        self.path = str(path)
        self.reason = reason


def write_atomic(path: Path, content: str | bytes) -> Path:
    """Write ``content`` (text as UTF-8) to ``path`` whole, or leave ``path`` as it was.

    The temporary file ``.<name>.<pid>.tmp`` beside ``path`` is removed on failure.
    Raises ResultsWriteError (also when the directory is missing: it is never created).
    """
    path = Path(path)
    data = content.encode("utf-8") if isinstance(content, str) else bytes(content)
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        descriptor = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
        try:
            with os.fdopen(descriptor, "wb") as handle:
                handle.write(data)
                handle.flush()
                os.fsync(handle.fileno())
        except BaseException:
            _remove(temporary)
            raise
        os.replace(temporary, path)
    except OSError as error:
        _remove(temporary)
        raise ResultsWriteError(path, error.strerror or str(error)) from None
    return path


def _remove(path: Path) -> None:
    with contextlib.suppress(OSError):
        path.unlink(missing_ok=True)


def as_write_failure(error: BaseException, root: Path) -> ResultsWriteError | None:
    """``error`` as a ResultsWriteError if it means the results under ``root`` cannot be
    written (an errno of ``WRITE_ERRNOS``, or a permission error on a path under ``root``);
    None for any other error."""
    if isinstance(error, ResultsWriteError):
        return error
    if not isinstance(error, OSError):
        return None
    filename = error.filename if isinstance(error.filename, str | Path) else None
    under_root = filename is not None and _is_under(Path(filename), Path(root))
    if error.errno in WRITE_ERRNOS or (under_root and error.errno in (errno.EACCES,
                                                                        errno.EPERM)):
        return ResultsWriteError(filename if filename is not None else f"a file under {root}",
                                 error.strerror or str(error))
    return None


def _is_under(path: Path, root: Path) -> bool:
    try:
        path.absolute().relative_to(root.absolute())
    except ValueError:
        return False
    return True
