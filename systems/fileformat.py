"""The one ``.npz`` file format of every saved result, with its identity, checked on load.

Every saved Reference, tracker, abstraction and controller is an ``.npz``
archive of plain arrays (no pickle) plus one header entry ``__format__``, a
JSON object::

    {"kind": "controller", "format_version": 1, "identity": {...}}

``kind`` says what the file holds, ``format_version`` how it is laid out,
and ``identity`` what it was made for: the plant (``Plant.identity()``:
name, n, m, names, bounds, a hash of the dynamics) and whatever else the
result depends on; it is never empty. :func:`load_arrays` refuses anything but
a regular file (a named pipe would block), a file of another kind, an unknown
version or an empty identity; it reads only the members of the kind's layout,
each after checking its ``.npy`` header (dtype, number of dimensions, a
declared size that matches the stored bytes, a total within memory), and
:class:`StoredArrays` checks each field (dtype, shape, range, finiteness) as
it is read; every refusal is one
:class:`~systems.errors.FileFormatError` naming the file and the field.
:func:`check_identity` compares a stored identity with the object a result is
bound to and raises :class:`~systems.errors.IdentityMismatchError` naming the
fields that differ.

One persistence pattern for every saved type: the type's own module owns its
``save`` and ``load`` (``Reference.save``, ``TwoStageTracker.save``, ...); a
``*_file.py`` helper beside it, where the layout is long enough to deserve one
(``systems/lqr/tracker_file.py``), reads and writes the type's fields as plain
data through this module, checks them, and never imports the type back.
"""

from __future__ import annotations

import json
import logging
import math
import os
import stat
import zipfile
from collections.abc import Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from systems.errors import (
    FileFormatError,
    IdentityMismatchError,
    MemoryLimitError,
    ParameterError,
)

_log = logging.getLogger(__name__)

HEADER = "__format__"
"""Name of the header entry in every archive."""

SCALAR_MEMBER_BYTES = 1 << 20
"""Largest 0-d member (one number or one text) a file may declare, in bytes."""

_NPY_MAGIC = b"\x93NUMPY"


def npz_path(path: str | Path) -> Path:
    """The path numpy writes for ``path`` (it appends ``.npz`` when missing)."""
    path = Path(path)
    return path if path.suffix == ".npz" else path.with_suffix(path.suffix + ".npz")


def save_arrays(path: str | Path, kind: str, version: int, arrays: Mapping[str, np.ndarray],
                identity: Mapping | None = None) -> Path:
    """Write ``arrays`` and the header to ``path``; returns the path written.

    ``identity`` (what the result was made for) must not be empty: such a file
    would bind to any plant, and :func:`load_arrays` refuses it.

    Raises
    ------
    ParameterError
        An empty ``identity``.
    """
    if HEADER in arrays:
        raise ValueError(f"save_arrays: {HEADER!r} is reserved for the header")
    if not identity:
        raise ParameterError(f"save_arrays: the {kind} has an empty identity; a saved result "
                             "must record what it was made for (Plant.identity()), since a file "
                             "without one is refused on load")
    header = json.dumps({"kind": kind, "format_version": int(version),
                         "identity": dict(identity or {})}, sort_keys=True)
    path = npz_path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, **{HEADER: np.array(header)}, **{k: np.asarray(v) for k, v in arrays.items()})
    return path


@dataclass(frozen=True, eq=False)
class StoredArrays:
    """The arrays of one loaded file and their header; each accessor validates its field."""

    path: Path
    kind: str
    version: int
    identity: dict
    arrays: dict

    def error(self, field: str, problem: str) -> FileFormatError:
        return FileFormatError(f"{self.path}: {self.kind} field {field!r} {problem}; the file is "
                               "corrupt or was not written by this toolkit", str(self.path),
                               field)

    def has(self, name: str) -> bool:
        return name in self.arrays

    def array(self, name: str, kind: str = "f", ndim: int | None = None,
              shape: Sequence[int | None] | None = None, finite: bool = True,
              lower: float | None = None, upper: float | None = None) -> np.ndarray:
        """Field ``name``: dtype kind in ``kind`` ("f" float, "i" integer, "b" bool, "u" ...)."""
        if name not in self.arrays:
            raise self.error(name, "is missing")
        value = self.arrays[name]
        if value.dtype.kind not in kind and not (value.size == 0 and "f" in kind):
            raise self.error(name, f"has dtype {value.dtype}, expected kind {kind!r}")
        if ndim is not None and value.ndim != ndim:
            raise self.error(name, f"has {value.ndim} dimensions, expected {ndim}")
        if shape is not None:
            expected = tuple(shape)
            if value.ndim != len(expected) or any(
                    e is not None and s != e for s, e in zip(value.shape, expected, strict=True)):
                raise self.error(name, f"has shape {value.shape}, expected {expected}")
        if value.dtype.kind in "fc" and finite and value.size and not np.all(np.isfinite(value)):
            raise self.error(name, "holds NaN or inf")
        if value.dtype.kind in "fiu" and value.size:
            if lower is not None and np.min(value) < lower:
                raise self.error(name, f"holds {np.min(value)}, below its lower bound {lower}")
            if upper is not None and np.max(value) > upper:
                raise self.error(name, f"holds {np.max(value)}, above its upper bound {upper}")
        return value

    def real(self, name: str, lower: float | None = None, upper: float | None = None,
             positive: bool = False, finite: bool = True) -> float:
        value = self.array(name, kind="fi", ndim=0, finite=finite, lower=lower, upper=upper)
        number = float(value)
        if positive and not number > 0:
            raise self.error(name, f"is {number}, expected > 0")
        return number

    def integer(self, name: str, lower: int | None = None, upper: int | None = None) -> int:
        return int(self.array(name, kind="iu", ndim=0, lower=lower, upper=upper))

    def flag(self, name: str) -> bool:
        return bool(self.array(name, kind="b", ndim=0))

    def text(self, name: str, choices: Sequence[str] | None = None) -> str:
        value = self.array(name, kind="U", ndim=0)
        text = str(value)
        if choices is not None and text not in choices:
            raise self.error(name, f"is {text!r}, expected one of {tuple(choices)}")
        return text


def load_arrays(path: str | Path, kind: str, versions: Sequence[int],
                members: Mapping[str, int | None],
                max_bytes: int | None = None) -> StoredArrays:
    """Open ``path`` as a ``kind`` file of one of ``versions`` and read its ``members``.

    ``members`` maps the name of every member of the kind's layout to the
    number of dimensions it must have (None: any). Only these members are read
    (anything else in the archive is ignored, never decompressed); a missing
    one is reported by the accessor that asks for it. Before a member is read,
    its ``.npy`` header is checked: no object dtype, the expected number of
    dimensions, a declared size (shape x itemsize) equal to the bytes the
    archive holds for it, at most :data:`SCALAR_MEMBER_BYTES` for a 0-d member,
    and all members together at most ``max_bytes`` (default: the machine's
    physical memory).

    Raises
    ------
    FileFormatError
        Missing, unreadable or non-regular file (a pipe, a directory, a
        device), a single ``.npy`` array, no header (a file from before
        headers, or not ours), another kind, an unsupported version, an empty
        identity, or a member whose header is malformed or inconsistent
        (naming the member).
    MemoryLimitError
        The declared members need more than ``max_bytes``.
    """
    path = Path(path)
    with _open_regular(path, kind) as handle, _archive(handle, path, kind) as archive:
        entries = {name[:-4]: info for info in archive.infolist()
                   if (name := info.filename).endswith(".npy")}
        if HEADER not in entries:
            raise FileFormatError(f"{path}: has no {HEADER!r} header, so it was not written by "
                                  f"this version of the toolkit; re-create the {kind}", str(path),
                                  HEADER)
        _declared_member(archive, entries[HEADER], path, HEADER, 0)
        header = _read_member(archive, entries[HEADER], path, HEADER)
        stored_kind, version, identity = _header(header, path, kind, versions)
        wanted = {name: entries[name] for name in members if name in entries}
        declared = {name: _declared_member(archive, info, path, name, members[name])
                    for name, info in wanted.items()}
        _check_total(declared, path, max_bytes)
        arrays = {name: _read_member(archive, info, path, name) for name, info in wanted.items()}
    return StoredArrays(path, kind, version, identity, arrays)


@contextmanager
def _open_regular(path: Path, kind: str):
    """``path`` opened for reading, refused unless it is a regular file (never blocks)."""
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise FileFormatError(f"{path}: no such file", str(path)) from None
    except OSError as error:
        raise FileFormatError(f"{path}: cannot be read ({error})", str(path)) from None
    if not stat.S_ISREG(mode):
        raise FileFormatError(f"{path}: is not a regular file (it is a {_file_type(mode)}); a "
                              f"{kind} is loaded from a regular .npz file", str(path))
    try:
        handle = open(path, "rb", opener=_open_nonblocking)
    except OSError as error:
        raise FileFormatError(f"{path}: cannot be read ({error})", str(path)) from None
    with handle:
        if not stat.S_ISREG(os.fstat(handle.fileno()).st_mode):  # replaced since the stat
            raise FileFormatError(f"{path}: is not a regular file", str(path))
        yield handle


def _open_nonblocking(path: str, flags: int) -> int:
    return os.open(path, flags | os.O_NONBLOCK)


def _file_type(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "directory"), (stat.S_ISFIFO, "named pipe"),
                       (stat.S_ISSOCK, "socket"), (stat.S_ISCHR, "character device"),
                       (stat.S_ISBLK, "block device")):
        if test(mode):
            return name
    return "special file"


@contextmanager
def _archive(handle, path: Path, kind: str):
    """The zip archive in ``handle``; FileFormatError for a single array or a non-archive."""
    if handle.read(len(_NPY_MAGIC)) == _NPY_MAGIC:
        raise FileFormatError(f"{path}: holds a single .npy array, not a {kind} archive (.npz)",
                              str(path))
    handle.seek(0)
    try:
        archive = zipfile.ZipFile(handle)
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as error:
        raise FileFormatError(f"{path}: not a readable .npz archive of a {kind} "
                              f"({type(error).__name__}: {error}); the file is truncated, "
                              "corrupt or of another format", str(path)) from None
    with archive:
        yield archive


def _header(value: np.ndarray, path: Path, kind: str, versions: Sequence[int]):
    """(kind, version, identity) of the header entry, each checked."""
    try:
        header = json.loads(str(value))
        stored_kind, version = header["kind"], int(header["format_version"])
        identity = header.get("identity", {})
    except (ValueError, KeyError, TypeError, AttributeError) as error:
        raise FileFormatError(f"{path}: its {HEADER!r} header is malformed ({error})", str(path),
                              HEADER) from None
    if stored_kind != kind:
        raise FileFormatError(f"{path}: holds a {stored_kind!r}, not a {kind!r}", str(path),
                              "kind")
    if version not in tuple(versions):
        raise FileFormatError(f"{path}: {kind} format version {version} is not supported (this "
                              f"toolkit reads {tuple(versions)})", str(path), "format_version")
    if not isinstance(identity, dict) or not identity:
        raise FileFormatError(f"{path}: its header records no identity (what the {kind} was made "
                              "for), so it could be bound to any plant; the file was altered or "
                              f"not written by this toolkit: re-create the {kind}", str(path),
                              "identity")
    return stored_kind, version, identity


def _member_error(path: Path, name: str, problem: str) -> FileFormatError:
    return FileFormatError(f"{path}: member {name!r} {problem}; the file is corrupt or was not "
                           "written by this toolkit", str(path), name)


def _declared_member(archive: zipfile.ZipFile, info: zipfile.ZipInfo, path: Path, name: str,
                     ndim: int | None) -> int:
    """Bytes the member ``name`` declares in its .npy header, checked before it is read."""
    try:
        with archive.open(info) as stream:
            version = np.lib.format.read_magic(stream)
            if version == (1, 0):
                shape, _, dtype = np.lib.format.read_array_header_1_0(stream)
            elif version == (2, 0):
                shape, _, dtype = np.lib.format.read_array_header_2_0(stream)
            else:
                raise ValueError(f"unsupported .npy version {version}")
            offset = stream.tell()
    except (zipfile.BadZipFile, OSError, ValueError, EOFError, SyntaxError) as error:
        raise _member_error(path, name, f"has an unreadable .npy header ({error})") from None
    if dtype.hasobject:
        raise _member_error(path, name, f"declares dtype {dtype} (Python objects)")
    if ndim is not None and len(shape) != ndim:
        raise _member_error(path, name, f"declares shape {shape}, expected {ndim} dimensions")
    declared = math.prod(shape) * dtype.itemsize
    held = info.file_size - offset
    if declared != held:
        raise _member_error(path, name, f"declares shape {shape} of {dtype} ({declared:,} bytes) "
                                        f"but the archive holds {held:,} bytes for it")
    if len(shape) == 0 and declared > SCALAR_MEMBER_BYTES:
        raise _member_error(path, name, f"is a single {dtype} value of {declared:,} bytes, more "
                                        f"than a scalar field may hold ({SCALAR_MEMBER_BYTES:,})")
    return declared


def _check_total(declared: Mapping[str, int], path: Path, max_bytes: int | None) -> None:
    limit = _physical_memory() if max_bytes is None else int(max_bytes)
    total = sum(declared.values())
    if total > limit:
        largest = max(declared, key=declared.__getitem__)
        raise MemoryLimitError(f"{path}: its members need {total / 2**20:,.1f} MiB to load "
                               f"(largest {largest!r}, {declared[largest] / 2**20:,.1f} MiB), more "
                               f"than the limit {limit / 2**20:,.1f} MiB", total, limit)


def _physical_memory() -> int:
    return int(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))


def _read_member(archive: zipfile.ZipFile, info: zipfile.ZipInfo, path: Path,
                 name: str) -> np.ndarray:
    """The array of one member, whose header :func:`_declared_member` has checked."""
    try:
        with archive.open(info) as stream:
            return np.lib.format.read_array(stream, allow_pickle=False)
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as error:
        raise _member_error(path, name, f"cannot be read ({type(error).__name__}: {error}); the "
                                        "file is truncated") from None


def identity_differences(expected: Mapping, stored: Mapping) -> list[str]:
    """Keys whose values differ between two identities (a key missing on one side differs)."""
    keys = sorted(set(expected) | set(stored))
    return [k for k in keys if _canonical(expected.get(k)) != _canonical(stored.get(k))]


def _canonical(value):
    return json.dumps(value, sort_keys=True, default=str)


def check_identity(expected: Mapping, stored: Mapping, what: str,
                   allow_mismatch: bool = False) -> tuple[str, ...]:
    """Refuse to bind a result made for ``stored`` to an object whose identity is ``expected``.

    An empty ``stored`` identity (a result built in memory from parts that
    carry none) is accepted. With ``allow_mismatch`` the differences are
    logged as a warning and returned instead of raised.

    Raises
    ------
    IdentityMismatchError
        Naming ``what`` and every differing field with both values.
    """
    if not stored:
        return ()
    differences = tuple(identity_differences(expected, stored))
    if not differences:
        return ()
    shown = "; ".join(f"{k}: made for {stored.get(k)!r}, given {expected.get(k)!r}"
                      for k in differences[:6])
    message = (f"{what} was made for another {stored.get('kind', 'plant')}: {shown}"
               + (" ..." if len(differences) > 6 else ""))
    if allow_mismatch:
        _log.warning("%s (allowed by the caller)", message)
        return differences
    raise IdentityMismatchError(message + "; use the matching plant, or pass "
                                "allow_identity_mismatch=True if this is intended", differences)
