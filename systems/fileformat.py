"""The one ``.npz`` file format of every saved result, with its identity, checked on load.

Every saved Reference, tracker, abstraction and controller is an ``.npz``
archive of plain arrays (no pickle) plus one header entry ``__format__``, a
JSON object::

    {"kind": "controller", "format_version": 1, "identity": {...}}

``kind`` says what the file holds, ``format_version`` how it is laid out,
and ``identity`` what it was made for: the plant (``Plant.identity()``:
name, n, m, names, bounds, a hash of the dynamics) and whatever else the
result depends on. :func:`load_arrays` refuses a file of another kind or an
unknown version, and :class:`StoredArrays` checks each field (dtype, shape,
range, finiteness) as it is read; every refusal is one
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
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from systems.errors import FileFormatError, IdentityMismatchError

_log = logging.getLogger(__name__)

HEADER = "__format__"
"""Name of the header entry in every archive."""


def npz_path(path: str | Path) -> Path:
    """The path numpy writes for ``path`` (it appends ``.npz`` when missing)."""
    path = Path(path)
    return path if path.suffix == ".npz" else path.with_suffix(path.suffix + ".npz")


def save_arrays(path: str | Path, kind: str, version: int, arrays: Mapping[str, np.ndarray],
                identity: Mapping | None = None) -> Path:
    """Write ``arrays`` and the header to ``path``; returns the path written."""
    if HEADER in arrays:
        raise ValueError(f"save_arrays: {HEADER!r} is reserved for the header")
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


def load_arrays(path: str | Path, kind: str, versions: Sequence[int]) -> StoredArrays:
    """Open ``path`` as a ``kind`` file of one of ``versions``; every array is read eagerly.

    Raises
    ------
    FileFormatError
        Missing or unreadable file, no header (a file from before headers, or
        not ours), another kind, or an unsupported version.
    """
    path = Path(path)
    try:
        # numpy's np.load(path) leaves its own handle open when the zip is truncated: open it
        # here, so that it is closed on every error path
        with open(path, "rb") as handle, np.load(handle, allow_pickle=False) as data:
            if not hasattr(data, "files"):
                raise FileFormatError(f"{path}: holds a single array, not a {kind} archive",
                                      str(path))
            arrays = {name: data[name] for name in data.files}
    except FileFormatError:
        raise
    except FileNotFoundError:
        raise FileFormatError(f"{path}: no such file", str(path)) from None
    except (zipfile.BadZipFile, OSError, ValueError, EOFError, KeyError) as error:
        raise FileFormatError(f"{path}: not a readable .npz archive of a {kind} "
                              f"({type(error).__name__}: {error}); the file is truncated, "
                              "corrupt or of another format", str(path)) from None
    if HEADER not in arrays:
        raise FileFormatError(f"{path}: has no {HEADER!r} header, so it was not written by this "
                              f"version of the toolkit; re-create the {kind}", str(path), HEADER)
    try:
        header = json.loads(str(arrays.pop(HEADER)))
        stored_kind, version = header["kind"], int(header["format_version"])
        identity = dict(header.get("identity", {}))
    except (ValueError, KeyError, TypeError) as error:
        raise FileFormatError(f"{path}: its {HEADER!r} header is malformed ({error})", str(path),
                              HEADER) from None
    if stored_kind != kind:
        raise FileFormatError(f"{path}: holds a {stored_kind!r}, not a {kind!r}", str(path),
                              "kind")
    if version not in tuple(versions):
        raise FileFormatError(f"{path}: {kind} format version {version} is not supported (this "
                              f"toolkit reads {tuple(versions)})", str(path), "format_version")
    return StoredArrays(path, kind, version, identity, arrays)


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
