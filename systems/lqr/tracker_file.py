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
:func:`read_tracker_fields`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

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


def write_tracker_fields(path: str | Path, fields: Mapping[str, object],
                         identity: Mapping) -> Path:
    """Write a tracker's fields to ``path`` (``.npz`` appended when missing); returns the path.

    ``fields`` maps every name of ARRAYS, SCALARS and TRAJECTORIES (PiecewisePolynomials)
    and ``"saturate"`` to its value; ``identity`` is the plant's ``Plant.identity()``.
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
    return save_arrays(path, KIND, VERSION, data, identity)


def read_tracker_fields(path: str | Path) -> tuple[dict, dict]:
    """(fields, identity) stored in ``path``, every field checked; FileFormatError otherwise.

    ``fields`` holds the same names :func:`write_tracker_fields` takes.
    """
    stored = load_arrays(path, KIND, (VERSION,), MEMBERS)
    x_f = stored.array("x_f", ndim=1)
    u_f = stored.array("u_f", ndim=1)
    n, m = x_f.size, u_f.size
    if n == 0 or m == 0:
        raise stored.error("x_f" if n == 0 else "u_f", "is empty")
    values = {"x_f": x_f, "u_f": u_f}
    for name, shape in (("Q", (n, n)), ("R", (m, m)), ("Qf", (n, n)), ("K_stage1", (m, n)),
                        ("S_stage1", (n, n))):
        values[name] = stored.array(name, shape=shape)
    values.update(_input_box(stored, m))
    t0, t_f = stored.real("t0"), stored.real("t_f")
    if not t0 < t_f:
        raise stored.error("t_f", f"is {t_f}, not after t0 = {t0}")
    values.update(t0=t0, t_f=t_f, saturate=stored.flag("saturate"),
                  stage2_solve_s=stored.real("stage2_solve_s", finite=False))
    values["reference_quality"] = (stored.text("reference_quality",
                                               ("", "solved", "acceptable", "failed"))
                                   if stored.has("reference_quality") else "")
    values["reference_reason"] = (stored.text("reference_reason")
                                  if stored.has("reference_reason") else "")
    shapes = {"K": (m, n), "S": (n, n), "k0": (m, 1), "x_ref": (n, 1), "u_ref": (m, 1)}
    for name in TRAJECTORIES:
        values[name] = _trajectory(stored, name, shapes[name], t0, t_f)
    return values, dict(stored.identity)


def _input_box(stored: StoredArrays, m: int) -> dict:
    lower = stored.array("input_lower", shape=(m,), finite=False)
    upper = stored.array("input_upper", shape=(m,), finite=False)
    for name, value in (("input_lower", lower), ("input_upper", upper)):
        if np.any(np.isnan(value)):
            raise stored.error(name, "holds NaN")
    if np.any(lower > upper):
        raise stored.error("input_upper", f"is {upper.tolist()}, below input_lower "
                           f"{lower.tolist()}")
    return {"input_lower": lower, "input_upper": upper}


def _trajectory(stored: StoredArrays, name: str, shape: tuple[int, int], t0: float, t_f: float):
    breaks = stored.array(f"{name}__breaks", ndim=1)
    if breaks.size < 2 or np.any(np.diff(breaks) <= 0):
        raise stored.error(f"{name}__breaks", "must hold >= 2 strictly increasing times")
    for end, expected in ((breaks[0], t0), (breaks[-1], t_f)):
        if abs(end - expected) > SPAN_TOLERANCE * max(1.0, abs(expected)):
            raise stored.error(f"{name}__breaks", f"span [{breaks[0]}, {breaks[-1]}], not the "
                               f"tracker's [t0, t_f] = [{t0}, {t_f}]")
    coefficients = stored.array(f"{name}__coefficients", ndim=4)
    segments, rows, cols, terms = coefficients.shape
    if (segments, rows, cols) != (breaks.size - 1, *shape) or terms < 1:
        raise stored.error(f"{name}__coefficients",
                           f"has shape {coefficients.shape}, expected ({breaks.size - 1}, "
                           f"{shape[0]}, {shape[1]}, degree + 1)")
    return from_arrays(breaks, coefficients)
