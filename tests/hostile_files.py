"""Damaged and hostile variants of a saved ``.npz`` file, shared by the tests of every saved type.

Each function takes the path of a good file written by a type's ``save`` and
rewrites it in place (or returns a new path) so that it is one variant the
loader must refuse with a :class:`~systems.errors.FileFormatError`, never a
raw ``TypeError`` / ``MemoryError``, a hang, or a silent success.
"""

import io
import json
import os
import shutil
import threading
import tracemalloc
import zipfile

import numpy as np

from systems.errors import FileFormatError
from systems.fileformat import HEADER


def _entries(path) -> dict[str, bytes]:
    with zipfile.ZipFile(path) as archive:
        return {name: archive.read(name) for name in archive.namelist()}


def _write(path, entries: dict[str, bytes]) -> None:
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in entries.items():
            archive.writestr(name, data)


def single_array(path) -> None:
    """Replace the archive by one ``.npy`` array (a ``.npy`` renamed ``.npz``)."""
    with open(path, "wb") as handle:
        np.save(handle, np.arange(4.0))


def huge_member(path, name: str, length: int = 10**12) -> None:
    """Member ``name`` declares shape (length,) in its header but holds only a few bytes."""
    entries = _entries(path)
    header = np.lib.format.header_data_from_array_1_0(np.zeros(1))
    header["shape"] = (length,)
    stream = io.BytesIO()
    np.lib.format.write_array_header_1_0(stream, header)
    entries[f"{name}.npy"] = stream.getvalue() + np.zeros(1).tobytes()
    _write(path, entries)


def unused_member(path, nbytes: int) -> None:
    """Append a compressed member of ``nbytes`` zeros that no reader asks for."""
    with zipfile.ZipFile(path, "a", compression=zipfile.ZIP_DEFLATED) as archive, \
            archive.open("padding.npy", "w", force_zip64=True) as stream:
        np.lib.format.write_array(stream, np.zeros(nbytes, dtype=np.uint8))


def header_identity(path, identity) -> None:
    """Replace the header's identity (``{}``: emptied, binding to any plant)."""
    with zipfile.ZipFile(path) as archive:
        with archive.open(f"{HEADER}.npy") as stream:
            header = json.loads(str(np.lib.format.read_array(stream)))
    header["identity"] = identity
    stream = io.BytesIO()
    np.lib.format.write_array(stream, np.array(json.dumps(header)))
    entries = _entries(path)
    entries[f"{HEADER}.npy"] = stream.getvalue()
    _write(path, entries)


def member_dtype(path, name: str, dtype) -> None:
    """Member ``name`` stored with another dtype (same values)."""
    entries = _entries(path)
    with zipfile.ZipFile(path) as archive, archive.open(f"{name}.npy") as stream:
        value = np.lib.format.read_array(stream)
    stream = io.BytesIO()
    np.lib.format.write_array(stream, value.astype(dtype))
    entries[f"{name}.npy"] = stream.getvalue()
    _write(path, entries)


def named_pipe(directory):
    """A named pipe called like a saved file."""
    path = directory / "pipe.npz"
    os.mkfifo(path)
    return path


def load_without_blocking(load, path, timeout_s: float = 10.0):
    """``load(path)`` in a thread; a load still blocked after the timeout fails the test.

    A blocked reader of a named pipe is released by opening the pipe for writing.
    Returns the exception the load raised (None if it returned).
    """
    outcome = {}

    def run():
        try:
            load(path)
        except BaseException as error:  # handed to the test
            outcome["error"] = error

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(timeout_s)
    if thread.is_alive():
        os.close(os.open(path, os.O_WRONLY | os.O_NONBLOCK))
        thread.join(timeout_s)
        raise AssertionError(f"loading the named pipe {path} blocked for {timeout_s} s")
    return outcome.get("error")


def peak_bytes(load, path) -> int:
    """Peak of the memory traced while ``load(path)`` runs."""
    tracemalloc.start()
    try:
        load(path)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


VARIANTS = ("single_array", "huge_member", "empty_identity", "named_pipe")
"""The variants :func:`variant` makes; each must be refused with a FileFormatError."""


def variant(name: str, good, directory, member: str):
    """A copy of the good file ``good`` in ``directory`` made into variant ``name``.

    ``member`` is the 1-D member that ``"huge_member"`` enlarges. Returns the
    path to load and the field the refusal must name.
    """
    if name == "named_pipe":
        return named_pipe(directory), ""
    path = directory / "hostile.npz"
    shutil.copyfile(good, path)
    if name == "single_array":
        single_array(path)
        return path, ""
    if name == "huge_member":
        huge_member(path, member)
        return path, member
    if name == "empty_identity":
        header_identity(path, {})
        return path, "identity"
    raise ValueError(f"unknown variant {name!r}")


def assert_refused(load, path, field: str) -> None:
    """``load(path)`` raises a FileFormatError naming ``path`` and ``field``, without blocking."""
    error = load_without_blocking(load, path)
    assert isinstance(error, FileFormatError), repr(error)
    assert error.path == str(path) and error.field == field, (error.path, error.field, error)
