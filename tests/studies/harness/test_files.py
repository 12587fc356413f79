"""A run's files are written whole or not at all; a failed write is one typed error."""

import errno
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from studies.harness.files import ResultsWriteError, as_write_failure, write_atomic

ROOT = Path(__file__).resolve().parents[3]


def test_write_atomic_replaces_the_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "report.md"
    target.write_text("old")
    assert write_atomic(target, "new") == target and target.read_text() == "new"
    write_atomic(target, b"\x00bytes")
    assert target.read_bytes() == b"\x00bytes" and os.listdir(tmp_path) == ["report.md"]


def test_write_atomic_past_the_file_size_limit_keeps_the_old_file():
    """RLIMIT_FSIZE in a child process (SIGXFSZ ignored: the write fails with EFBIG)."""
    code = textwrap.dedent("""
        import os, resource, signal, sys, tempfile
        from pathlib import Path
        from studies.harness.files import ResultsWriteError, write_atomic
        directory = Path(tempfile.mkdtemp())
        target = directory / "report.html"
        target.write_text("the old report")
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))
        try:
            write_atomic(target, "x" * 10_000)
        except ResultsWriteError as error:
            print(error)
        print(target.read_text(), sorted(os.listdir(directory)))
    """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT, timeout=60)
    assert done.returncode == 0, done.stderr
    error, state = done.stdout.splitlines()
    assert error.startswith("could not write the results: ") and \
        error.endswith("report.html: File too large")
    assert state == "the old report ['report.html']"


def test_write_atomic_never_makes_a_missing_directory(tmp_path):
    with pytest.raises(ResultsWriteError, match="gone/run.json: No such file") as info:
        write_atomic(tmp_path / "gone" / "run.json", "{}")
    assert info.value.path == str(tmp_path / "gone" / "run.json")
    assert not (tmp_path / "gone").exists()


@pytest.mark.parametrize("error, inside, expected", [
    (OSError(errno.ENOSPC, "No space left on device"), False, True),
    (OSError(errno.EFBIG, "File too large"), False, True),
    (OSError(errno.EACCES, "Permission denied", "RUN/figure.png"), True, True),
    (OSError(errno.EACCES, "Permission denied", "/etc/shadow"), False, False),
    (FileNotFoundError(errno.ENOENT, "No such file", "RUN/input.npz"), True, False),
    (ValueError("a study's own bug"), False, False),
])
def test_only_errors_that_mean_the_results_cannot_be_written_are_write_failures(
        tmp_path, error, inside, expected):
    if isinstance(error, OSError) and isinstance(error.filename, str):
        error.filename = error.filename.replace("RUN", str(tmp_path))
    failure = as_write_failure(error, tmp_path)
    assert (failure is not None) == expected
    if expected:
        assert isinstance(failure, ResultsWriteError) and error.strerror in str(failure)
