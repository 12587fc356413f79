"""The controller file: kind ``"abcd_controller"``, format version 1, every field checked.

Plain arrays only (``systems.fileformat``): :func:`write_controller_file`
takes the fields of a ``Controller`` by name and :func:`read_controller_file`
returns them, checked -- dtype, shape, cells inside the grid and sorted, input
indices in [-1, M), an input on every cell that needs one, the chosen input
among the allowed ones, tau > 0, the specification -- so ``Controller.load``
builds the object from them and a damaged file never reaches the closed loop.
The allowed inputs are stored bit-packed per cell. A refusal is one
:class:`~systems.errors.FileFormatError` naming the file and the field.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from systems.abcd.file_fields import (
    FORMAT_VERSION,
    GRID_MEMBERS,
    check_identity_agrees,
    file_identity,
    read_cells,
    read_grid,
    read_plant_identity,
)
from systems.abcd.synthesis import SPECIFICATIONS, STAY_SPECIFICATIONS
from systems.fileformat import load_arrays, save_arrays

CONTROLLER_KIND = "abcd_controller"
"""The ``kind`` in the header of a controller file."""

MEMBERS = ({"inputs": 2, "cells": 1, "value": 1, "input_index": 1, "allowed": 2,
            "goal_input": 1} | dict.fromkeys(("specification", "tau", "allowed_columns",
                                              "inter_sample"), 0) | GRID_MEMBERS)
"""The members of a controller file and their numbers of dimensions (the only ones read)."""


def write_controller_file(path: str | Path, fields: Mapping) -> Path:
    """Write a controller's fields (``Controller`` attribute names) to ``path``."""
    c = fields
    allowed = c["allowed"]
    arrays = {"specification": np.array(c["specification"]), "inputs": c["inputs"],
              "tau": np.array(c["tau"]), "cells": c["cells"], "value": c["value"],
              "input_index": c["input_index"], "allowed": np.packbits(allowed, axis=1),
              "allowed_columns": np.array(allowed.shape[1]), "goal_input": c["goal_input"],
              "inter_sample": np.array(c["inter_sample"]), **c["grid"].as_arrays("grid")}
    return save_arrays(path, CONTROLLER_KIND, FORMAT_VERSION, arrays,
                       file_identity(c["plant_identity"], c["grid"], c["inputs"], c["tau"],
                                     specification=c["specification"],
                                     inter_sample=bool(c["inter_sample"])))


def read_controller_file(path: str | Path) -> dict:
    """The checked fields of a controller file, as ``Controller``'s keyword arguments."""
    stored = load_arrays(path, CONTROLLER_KIND, (FORMAT_VERSION,), MEMBERS)
    grid = read_grid(stored)
    specification = stored.text("specification", SPECIFICATIONS)
    check_identity_agrees(stored, "specification", specification)
    inputs = stored.array("inputs", ndim=2)
    M, m = inputs.shape
    tau = stored.real("tau", positive=True)
    check_identity_agrees(stored, "tau", tau)
    cells = read_cells(stored, "cells", grid)
    W = cells.size
    value = stored.array("value", kind="i", shape=(W,), lower=0)
    index = stored.array("input_index", kind="i", shape=(W,), lower=-1, upper=M - 1)
    columns = stored.integer("allowed_columns", lower=0)
    if columns != M:
        raise stored.error("allowed_columns", f"is {columns}, the controller has {M} inputs")
    packed = stored.array("allowed", kind="u", shape=(W, (M + 7) // 8))
    if packed.dtype != np.uint8:
        raise stored.error("allowed", f"has dtype {packed.dtype}, expected uint8 (bit-packed "
                                      "allowed inputs)")
    allowed = np.unpackbits(packed, axis=1, count=M).astype(bool)
    needs_input = np.ones(W, dtype=bool) if specification == "safe" else value > 0
    if specification in STAY_SPECIFICATIONS:
        needs_input[:] = True
    if np.any(index[needs_input] < 0):
        raise stored.error("input_index", "is -1 on a cell that needs an input")
    chosen = np.flatnonzero(index >= 0)
    if not np.all(allowed[chosen, index[chosen]]):
        raise stored.error("allowed", "does not allow a cell's chosen input")
    return dict(specification=specification, grid=grid, inputs=inputs, tau=tau, cells=cells,
                value=value.astype(np.int32), input_index=index.astype(np.int32),
                allowed=allowed, goal_input=stored.array("goal_input", shape=(m,)),
                inter_sample=stored.flag("inter_sample"),
                plant_identity=read_plant_identity(stored))
