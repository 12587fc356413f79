"""The two-stage tracker's ``.npz`` file: written with its plant's identity, read field by field.

Layout (systems/fileformat.py, kind ``"two_stage_tracker"``, version 1): the
arrays Q, R, Qf, x_f, u_f, K_stage1, S_stage1, input_lower, input_upper; the
scalars t0, t_f, stage2_solve_s, saturate; the texts reference_quality and
reference_reason (optional: a file without them reads as ""); and each trajectory K, S, k0,
x_ref, u_ref as ``<name>__breaks`` (S + 1,) and ``<name>__coefficients``
(S, rows, cols, degree + 1) (systems/lqr/piecewise.py). The header's
identity is the plant's ``Plant.identity()``.

On load n and m come from x_f and u_f, and every other field must agree:
shapes, finiteness (input bounds may be infinite, never NaN), input_lower <=
input_upper, t0 < t_f, breaks strictly increasing and spanning [t0, t_f].
Any violation is one :class:`~systems.errors.FileFormatError` naming the
file and the field.

This module reads and writes the fields as plain data (arrays, scalars,
PiecewisePolynomials, the identity dict) and never imports the tracker:
``TwoStageTracker.save`` and ``TwoStageTracker.load`` (systems/lqr/tracker.py)
own the persistence and call :func:`write_tracker_fields` and
:func:`read_tracker_fields`; :func:`tracker_arrays` and :func:`tracker_fields` are the same
layout under a prefix, for a file that holds a tracker beside other fields (an LQG design,
systems/estimation/lqg_file.py).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from systems.fileformat import StoredArrays, load_arrays, save_arrays
from systems.lqr.piecewise import from_arrays, to_arrays

KIND = "two_stage_tracker"
VERSION = 1
ARRAYS = ("Q", "R", "Qf", "x_f", "u_f", "K_stage1", "S_stage1", "input_lower", "input_upper")
SCALARS = ("t0", "t_f", "stage2_solve_s")
TRAJECTORIES = ("K", "S", "k0", "x_ref", "u_ref")
TEXTS = ("reference_quality", "reference_reason")
MEMBERS = (dict(zip(ARRAYS, (2, 2, 2, 1, 1, 2, 2, 1, 1), strict=True))
           | dict.fromkeys(SCALARS + TEXTS + ("saturate",), 0)
           | {f"{name}__{part}": ndim for name in TRAJECTORIES
              for part, ndim in (("breaks", 1), ("coefficients", 4))})
"""The members of a tracker file and their numbers of dimensions (the only ones read)."""
SPAN_TOLERANCE = 1e-9
"""Trajectory breaks must start and end within this (relative to max(1, |t|)) of t0, t_f."""


def tracker_members(prefix: str = "") -> dict[str, int]:
    """:data:`MEMBERS` under ``prefix`` (a file that holds a tracker beside other fields)."""
    return {prefix + name: ndim for name, ndim in MEMBERS.items()}


def tracker_arrays(fields: Mapping[str, object], prefix: str = "") -> dict[str, np.ndarray]:
    """A tracker's fields as the plain arrays of its layout, each name under ``prefix``.

    ``fields`` maps every name of ARRAYS, SCALARS and TRAJECTORIES (PiecewisePolynomials)
    and ``"saturate"`` to its value.
    """
    data = {name: np.asarray(fields[name], dtype=float) for name in ARRAYS}
    for name in SCALARS:
        data[name] = np.float64(fields[name])
    data["saturate"] = np.bool_(fields["saturate"])
    for name in TEXTS:
        data[name] = np.str_(fields.get(name, ""))
    for name in TRAJECTORIES:
        breaks, coefficients = to_arrays(fields[name])
        data[f"{name}__breaks"] = breaks
        data[f"{name}__coefficients"] = coefficients
    return {prefix + name: value for name, value in data.items()}


def write_tracker_fields(path: str | Path, fields: Mapping[str, object],
                         identity: Mapping) -> Path:
    """Write a tracker's fields to ``path`` (``.npz`` appended when missing); returns the path.

    ``fields`` as for :func:`tracker_arrays`; ``identity`` is the plant's ``Plant.identity()``.
    """
    return save_arrays(path, KIND, VERSION, tracker_arrays(fields), identity)


def read_tracker_fields(path: str | Path) -> tuple[dict, dict]:
    """(fields, identity) stored in ``path``, every field checked; FileFormatError otherwise.

    ``fields`` holds the same names :func:`write_tracker_fields` takes.
    """
    stored = load_arrays(path, KIND, (VERSION,), MEMBERS)
    return tracker_fields(stored), dict(stored.identity)


def tracker_fields(stored: StoredArrays, prefix: str = "") -> dict:
    """The tracker's fields read from ``stored`` (names under ``prefix``), every one checked
    (module docstring); FileFormatError naming the field otherwise."""
    p = prefix
    x_f = stored.array(p + "x_f", ndim=1)
    u_f = stored.array(p + "u_f", ndim=1)
    n, m = x_f.size, u_f.size
    if n == 0 or m == 0:
        raise stored.error(p + ("x_f" if n == 0 else "u_f"), "is empty")
    values = {"x_f": x_f, "u_f": u_f}
    for name, shape in (("Q", (n, n)), ("R", (m, m)), ("Qf", (n, n)), ("K_stage1", (m, n)),
                        ("S_stage1", (n, n))):
        values[name] = stored.array(p + name, shape=shape)
    values.update(_input_box(stored, m, p))
    t0, t_f = stored.real(p + "t0"), stored.real(p + "t_f")
    if not t0 < t_f:
        raise stored.error(p + "t_f", f"is {t_f}, not after t0 = {t0}")
    values.update(t0=t0, t_f=t_f, saturate=stored.flag(p + "saturate"),
                  stage2_solve_s=stored.real(p + "stage2_solve_s", finite=False))
    values["reference_quality"] = (stored.text(p + "reference_quality",
                                               ("", "solved", "acceptable", "failed"))
                                   if stored.has(p + "reference_quality") else "")
    values["reference_reason"] = (stored.text(p + "reference_reason")
                                  if stored.has(p + "reference_reason") else "")
    shapes = {"K": (m, n), "S": (n, n), "k0": (m, 1), "x_ref": (n, 1), "u_ref": (m, 1)}
    for name in TRAJECTORIES:
        values[name] = read_trajectory(stored, p + name, shapes[name], t0, t_f, "tracker")
    return values


def _input_box(stored: StoredArrays, m: int, prefix: str) -> dict:
    lower = stored.array(prefix + "input_lower", shape=(m,), finite=False)
    upper = stored.array(prefix + "input_upper", shape=(m,), finite=False)
    for name, value in (("input_lower", lower), ("input_upper", upper)):
        if np.any(np.isnan(value)):
            raise stored.error(prefix + name, "holds NaN")
    if np.any(lower > upper):
        raise stored.error(prefix + "input_upper", f"is {upper.tolist()}, below input_lower "
                           f"{lower.tolist()}")
    return {"input_lower": lower, "input_upper": upper}


def read_trajectory(stored: StoredArrays, name: str, shape: tuple[int, int], t0: float,
                    t_f: float, owner: str = "tracker") -> PiecewisePolynomial:
    """The PiecewisePolynomial stored as ``<name>__breaks`` and ``<name>__coefficients``,
    checked: breaks strictly increasing and spanning [t0, t_f] (the ``owner``'s), values of
    ``shape``; FileFormatError naming the member otherwise."""
    breaks = stored.array(f"{name}__breaks", ndim=1)
    if breaks.size < 2 or np.any(np.diff(breaks) <= 0):
        raise stored.error(f"{name}__breaks", "must hold >= 2 strictly increasing times")
    for end, expected in ((breaks[0], t0), (breaks[-1], t_f)):
        if abs(end - expected) > SPAN_TOLERANCE * max(1.0, abs(expected)):
            raise stored.error(f"{name}__breaks", f"span [{breaks[0]}, {breaks[-1]}], not the "
                               f"{owner}'s [t0, t_f] = [{t0}, {t_f}]")
    coefficients = stored.array(f"{name}__coefficients", ndim=4)
    segments, rows, cols, terms = coefficients.shape
    if (segments, rows, cols) != (breaks.size - 1, *shape) or terms < 1:
        raise stored.error(f"{name}__coefficients",
                           f"has shape {coefficients.shape}, expected ({breaks.size - 1}, "
                           f"{shape[0]}, {shape[1]}, degree + 1)")
    return from_arrays(breaks, coefficients)
