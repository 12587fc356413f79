"""The compact controller file: kind ``"abcd_compact_controller"``, format version 1.

Plain arrays only (``systems.fileformat``): :func:`write_compact_controller_file`
takes a ``CompactController``'s fields by name and
:func:`read_compact_controller_file` returns them checked -- the grid, the
window inside it, each table's encoding, size, dtype (unsigned), run starts
(strictly increasing from 0, inside the window), symbols below M + 2, tau > 0,
the specification and the rule agreeing with the header's identity -- with the
two tables as ``CellTable`` keyword arguments, so ``CompactController.load``
builds the object and a damaged file never reaches a closed loop or the C
export. A refusal is one :class:`~systems.errors.FileFormatError` naming the
file and the field.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from systems.abcd.cell_table import ENCODINGS
from systems.abcd.file_fields import (
    FORMAT_VERSION,
    GRID_MEMBERS,
    check_identity_agrees,
    file_identity,
    read_grid,
    read_plant_identity,
)
from systems.abcd.synthesis import SPECIFICATIONS
from systems.fileformat import StoredArrays, load_arrays, save_arrays

COMPACT_CONTROLLER_KIND = "abcd_compact_controller"
"""The ``kind`` in the header of a compact controller file."""

TABLES = ("symbols", "values")
"""The two tables of a compact controller."""

MEMBERS = ({"inputs": 2, "goal_input": 1, "window_lower": 1, "window_counts": 1}
           | dict.fromkeys(("specification", "tau", "inter_sample", "rule"), 0)
           | {f"{t}_{part}": nd for t in TABLES
              for part, nd in (("encoding", 0), ("size", 0), ("starts", 1), ("entries", 1))}
           | GRID_MEMBERS)
"""The members of a compact controller file and their numbers of dimensions."""


def write_compact_controller_file(path: str | Path, fields: Mapping) -> Path:
    """Write a compact controller's fields (``CompactController`` attribute names)."""
    c = fields
    arrays = {"specification": np.array(c["specification"]), "inputs": c["inputs"],
              "tau": np.array(c["tau"]), "goal_input": c["goal_input"],
              "window_lower": c["window_lower"], "window_counts": c["window_counts"],
              "inter_sample": np.array(c["inter_sample"]), "rule": np.array(c["rule"]),
              **c["symbols"].as_arrays("symbols"), **c["values"].as_arrays("values"),
              **c["grid"].as_arrays("grid")}
    return save_arrays(path, COMPACT_CONTROLLER_KIND, FORMAT_VERSION, arrays,
                       file_identity(c["plant_identity"], c["grid"], c["inputs"], c["tau"],
                                     specification=c["specification"],
                                     inter_sample=bool(c["inter_sample"]), rule=c["rule"]))


def read_compact_controller_file(path: str | Path) -> dict:
    """The checked fields of a compact controller file, as ``CompactController``'s arguments."""
    stored = load_arrays(path, COMPACT_CONTROLLER_KIND, (FORMAT_VERSION,), MEMBERS)
    grid = read_grid(stored)
    specification = stored.text("specification", SPECIFICATIONS)
    check_identity_agrees(stored, "specification", specification)
    rule = stored.text("rule")
    check_identity_agrees(stored, "rule", rule)
    inputs = stored.array("inputs", ndim=2)
    M, m = inputs.shape
    tau = stored.real("tau", positive=True)
    check_identity_agrees(stored, "tau", tau)
    n = grid.dim
    lower = stored.array("window_lower", kind="iu", shape=(n,), lower=0).astype(np.int64)
    counts = stored.array("window_counts", kind="iu", shape=(n,), lower=1).astype(np.int64)
    if np.any(lower + counts > grid.counts):
        raise stored.error("window_counts", f"make the window {lower.tolist()} + "
                                            f"{counts.tolist()} leave the grid of "
                                            f"{grid.counts.tolist()} cells")
    size = int(np.prod(counts))
    symbols = read_table(stored, "symbols", size, M + 1)
    values = read_table(stored, "values", size, None)
    return dict(specification=specification, grid=grid, inputs=inputs, tau=tau,
                goal_input=stored.array("goal_input", shape=(m,)), window_lower=lower,
                window_counts=counts, symbols=symbols, values=values,
                inter_sample=stored.flag("inter_sample"),
                plant_identity=read_plant_identity(stored), rule=rule)


def read_table(stored: StoredArrays, name: str, size: int, largest: int | None) -> dict:
    """One table's ``CellTable`` arguments, checked against the window's ``size``."""
    encoding = stored.text(f"{name}_encoding", ENCODINGS)
    if stored.integer(f"{name}_size", lower=0) != size:
        raise stored.error(f"{name}_size", f"is not the window's {size} cells")
    if encoding == "dense":
        entries = stored.array(f"{name}_entries", kind="u", shape=(size,), upper=largest)
        starts = stored.array(f"{name}_starts", kind="u", shape=(0,))
        return dict(encoding=encoding, size=size, starts=starts, entries=entries)
    starts = stored.array(f"{name}_starts", kind="u", ndim=1, upper=max(size - 1, 0))
    entries = stored.array(f"{name}_entries", kind="u", shape=starts.shape, upper=largest)
    if size and (starts.size == 0 or int(starts[0]) != 0):
        raise stored.error(f"{name}_starts", "does not start at position 0")
    if starts.size > 1 and np.any(np.diff(starts.astype(np.int64)) <= 0):
        raise stored.error(f"{name}_starts", "is not strictly increasing")
    return dict(encoding=encoding, size=size, starts=starts, entries=entries)
