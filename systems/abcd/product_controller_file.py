"""The product controller file: kind ``"abcd_product_controller"``, format version 1, checked.

Plain arrays only (``systems.fileformat``): :func:`write_product_controller_file` takes
the fields of a ``ProductController`` by name, :func:`read_product_controller_file`
returns them checked -- dtypes and shapes, cells inside the grid and sorted, automaton
successors in 0..Q-1, values >= -1, input indices in [-1, M), an input on every winning
(q, x2) that needs one (value > 0, and every winning state of a Büchi controller), the
initial state in range, tau > 0, the condition -- so ``ProductController.load`` builds
the object from them and a damaged file never reaches the closed loop. A refusal is one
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
from systems.abcd.specification import CONDITIONS
from systems.fileformat import load_arrays, save_arrays

PRODUCT_CONTROLLER_KIND = "abcd_product_controller"
"""The ``kind`` in the header of a product controller file."""

MEMBERS = ({"inputs": 2, "cells": 1, "accepting": 1, "next_state": 2, "value": 2,
            "input_index": 2, "goal_input": 1}
           | dict.fromkeys(("condition", "description", "tau", "initial_state",
                            "inter_sample"), 0) | GRID_MEMBERS)
"""The members of a product controller file and their numbers of dimensions."""


def write_product_controller_file(path: str | Path, fields: Mapping) -> Path:
    """Write a product controller's fields (``ProductController`` attribute names)."""
    c = fields
    arrays = {"condition": np.array(c["condition"]), "description": np.array(c["description"]),
              "inputs": c["inputs"], "tau": np.array(c["tau"]), "cells": c["cells"],
              "initial_state": np.array(c["initial_state"]), "accepting": c["accepting"],
              "next_state": c["next_state"], "value": c["value"],
              "input_index": c["input_index"], "goal_input": c["goal_input"],
              "inter_sample": np.array(c["inter_sample"]), **c["grid"].as_arrays("grid")}
    return save_arrays(path, PRODUCT_CONTROLLER_KIND, FORMAT_VERSION, arrays,
                       file_identity(c["plant_identity"], c["grid"], c["inputs"], c["tau"],
                                     condition=c["condition"],
                                     automaton_states=int(np.size(c["accepting"]))))


def read_product_controller_file(path: str | Path) -> dict:
    """The checked fields of a product controller file, as ``ProductController``'s keywords."""
    stored = load_arrays(path, PRODUCT_CONTROLLER_KIND, (FORMAT_VERSION,), MEMBERS)
    grid = read_grid(stored)
    condition = stored.text("condition", CONDITIONS)
    check_identity_agrees(stored, "condition", condition)
    inputs = stored.array("inputs", ndim=2)
    M, m = inputs.shape
    tau = stored.real("tau", positive=True)
    check_identity_agrees(stored, "tau", tau)
    cells = read_cells(stored, "cells", grid)
    accepting = stored.array("accepting", kind="b", ndim=1)
    Q, W = accepting.size, cells.size
    if Q == 0 or not accepting.any():
        raise stored.error("accepting", "marks no accepting automaton state")
    initial = stored.integer("initial_state", lower=0, upper=Q - 1)
    table = stored.array("next_state", kind="i", shape=(Q, W), lower=0, upper=Q - 1)
    value = stored.array("value", kind="i", shape=(Q, W), lower=-1)
    index = stored.array("input_index", kind="i", shape=(Q, W), lower=-1, upper=M - 1)
    needs = value > 0 if condition == "co_safe" else value >= 0
    if np.any(index[needs] < 0):
        raise stored.error("input_index", "is -1 on a winning product state that needs an input")
    return dict(condition=condition, description=stored.text("description"), grid=grid,
                inputs=inputs, tau=tau, cells=cells, initial_state=initial,
                accepting=accepting.astype(bool), next_state=table.astype(np.int16),
                value=value.astype(np.int32), input_index=index.astype(np.int32),
                goal_input=stored.array("goal_input", shape=(m,)),
                inter_sample=stored.flag("inter_sample"),
                plant_identity=read_plant_identity(stored))
