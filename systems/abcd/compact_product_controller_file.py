"""The compact product controller file: kind ``"abcd_compact_product_controller"``, version 1.

Plain arrays only (``systems.fileformat``), written and read as the compact
controller's (``compact_controller_file``) plus the automaton: the condition, its
description, q_init, the accepting states, the transition table (C, Q) of the label
classes, and the class table. On load every field is checked -- the window in the grid,
each table covering its size (K cells; Q K product states), class entries at most C,
transitions and q_init below Q, symbols below M + 2 -- and a refusal is one
:class:`~systems.errors.FileFormatError` naming the file and the field.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from systems.abcd.compact_controller_file import read_table
from systems.abcd.file_fields import (
    FORMAT_VERSION,
    GRID_MEMBERS,
    check_identity_agrees,
    file_identity,
    read_grid,
    read_plant_identity,
)
from systems.abcd.specification import CONDITIONS
from systems.fileformat import load_arrays, save_arrays

COMPACT_PRODUCT_CONTROLLER_KIND = "abcd_compact_product_controller"
"""The ``kind`` in the header of a compact product controller file."""

TABLES = ("classes", "symbols", "values")

MEMBERS = ({"inputs": 2, "goal_input": 1, "window_lower": 1, "window_counts": 1,
            "accepting": 1, "transitions": 2}
           | dict.fromkeys(("condition", "description", "tau", "inter_sample", "rule",
                            "initial_state"), 0)
           | {f"{t}_{part}": nd for t in TABLES
              for part, nd in (("encoding", 0), ("size", 0), ("starts", 1), ("entries", 1))}
           | GRID_MEMBERS)
"""The members of a compact product controller file and their numbers of dimensions."""


def write_compact_product_controller_file(path: str | Path, fields: Mapping) -> Path:
    """Write a compact product controller's fields (attribute names)."""
    c = fields
    arrays = {"condition": np.array(c["condition"]), "description": np.array(c["description"]),
              "inputs": c["inputs"], "tau": np.array(c["tau"]), "goal_input": c["goal_input"],
              "initial_state": np.array(int(c["initial_state"])), "accepting": c["accepting"],
              "transitions": c["transitions"], "window_lower": c["window_lower"],
              "window_counts": c["window_counts"], "inter_sample": np.array(c["inter_sample"]),
              "rule": np.array(c["rule"]), **c["grid"].as_arrays("grid")}
    for name in TABLES:
        arrays |= c[name].as_arrays(name)
    return save_arrays(path, COMPACT_PRODUCT_CONTROLLER_KIND, FORMAT_VERSION, arrays,
                       file_identity(c["plant_identity"], c["grid"], c["inputs"], c["tau"],
                                     condition=c["condition"], description=c["description"],
                                     inter_sample=bool(c["inter_sample"]), rule=c["rule"]))


def read_compact_product_controller_file(path: str | Path) -> dict:
    """The checked fields of a compact product controller file, as the type's arguments."""
    stored = load_arrays(path, COMPACT_PRODUCT_CONTROLLER_KIND, (FORMAT_VERSION,), MEMBERS)
    grid = read_grid(stored)
    fields = {}
    for name, choices in (("condition", CONDITIONS), ("description", None), ("rule", None)):
        fields[name] = stored.text(name, choices)
        check_identity_agrees(stored, name, fields[name])
    inputs = stored.array("inputs", ndim=2)
    M, m = inputs.shape
    tau = stored.real("tau", positive=True)
    check_identity_agrees(stored, "tau", tau)
    accepting = stored.array("accepting", kind="b", ndim=1)
    Q = accepting.size
    if Q == 0:
        raise stored.error("accepting", "holds no automaton state")
    n = grid.dim
    lower = stored.array("window_lower", kind="iu", shape=(n,), lower=0).astype(np.int64)
    counts = stored.array("window_counts", kind="iu", shape=(n,), lower=1).astype(np.int64)
    if np.any(lower + counts > grid.counts):
        raise stored.error("window_counts", f"make the window {lower.tolist()} + "
                                            f"{counts.tolist()} leave the grid of "
                                            f"{grid.counts.tolist()} cells")
    K = int(np.prod(counts))
    transitions = stored.array("transitions", kind="u", shape=(None, Q), upper=Q - 1)
    return dict(fields, grid=grid, inputs=inputs, tau=tau,
                goal_input=stored.array("goal_input", shape=(m,)),
                initial_state=stored.integer("initial_state", lower=0, upper=Q - 1),
                accepting=accepting.astype(bool), window_lower=lower, window_counts=counts,
                classes=read_table(stored, "classes", K, transitions.shape[0]),
                transitions=transitions,
                symbols=read_table(stored, "symbols", Q * K, M + 1),
                values=read_table(stored, "values", Q * K, None),
                inter_sample=stored.flag("inter_sample"),
                plant_identity=read_plant_identity(stored))
