"""Abstraction and Controller files: ``systems.fileformat`` archives, every field checked on load.

Kinds ``"abcd_abstraction"`` and ``"abcd_controller"``, format version 1. The
header's identity records what the file was made for: the plant
(``Plant.identity()``, or None when it was built from a bare vector field),
the grid, the number of inputs, tau, and the controller's specification.
Loading checks every array -- dtype, shape, consistency of the shapes with
each other, index ranges (cells inside the grid and sorted, input indices in
[-1, M), post boxes inside the grid), finiteness, tau > 0, the specification
-- and raises one :class:`~systems.errors.FileFormatError` naming the file and
the field, so a damaged file never reaches the closed loop.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from systems.abcd.abstraction import Abstraction
from systems.abcd.controller import Controller
from systems.abcd.grid import UniformGrid
from systems.abcd.synthesis import SPECIFICATIONS, STAY_SPECIFICATIONS
from systems.errors import FileFormatError, ToolkitError
from systems.fileformat import StoredArrays, load_arrays, save_arrays

ABSTRACTION_KIND, CONTROLLER_KIND = "abcd_abstraction", "abcd_controller"
FORMAT_VERSION = 1


def grid_identity(grid: UniformGrid) -> dict:
    """The grid as plain JSON data (part of every file's identity)."""
    return {"origin": grid.origin.tolist(), "eta": grid.eta.tolist(),
            "counts": grid.counts.tolist(), "periodic": list(grid.periodic)}


def _identity(plant_identity: dict, grid: UniformGrid, inputs: np.ndarray, tau: float,
              **extra) -> dict:
    return {"plant": plant_identity or None, "grid": grid_identity(grid),
            "num_inputs": int(inputs.shape[0]), "tau": float(tau), **extra}


def save_abstraction(a: Abstraction, path: str | Path) -> Path:
    arrays = {name: getattr(a, name) for name in (
        "inputs", "domain_cells", "avoid_cells", "post_offset", "post_extent", "radii",
        "measurement_error", "offset_min", "offset_max")}
    arrays.update(tau=np.array(a.tau), num_transitions=np.array(a.num_transitions),
                  seconds=np.array(a.seconds), inter_sample=np.array(a.inter_sample),
                  **a.grid.as_arrays("grid"))
    return save_arrays(path, ABSTRACTION_KIND, FORMAT_VERSION, arrays,
                       _identity(a.plant_identity, a.grid, a.inputs, a.tau,
                                 inter_sample=bool(a.inter_sample)))


def save_controller(c: Controller, path: str | Path) -> Path:
    arrays = {"specification": np.array(c.specification), "inputs": c.inputs,
              "tau": np.array(c.tau), "cells": c.cells, "value": c.value,
              "input_index": c.input_index, "allowed": np.packbits(c.allowed, axis=1),
              "allowed_columns": np.array(c.allowed.shape[1]), "goal_input": c.goal_input,
              "inter_sample": np.array(c.inter_sample), **c.grid.as_arrays("grid")}
    return save_arrays(path, CONTROLLER_KIND, FORMAT_VERSION, arrays,
                       _identity(c.plant_identity, c.grid, c.inputs, c.tau,
                                 specification=c.specification,
                                 inter_sample=bool(c.inter_sample)))


def _grid(stored: StoredArrays) -> UniformGrid:
    origin = stored.array("grid_origin", ndim=1)
    n = origin.size
    eta = stored.array("grid_eta", shape=(n,))
    if np.any(eta <= 0):
        raise stored.error("grid_eta", f"holds {eta.tolist()}, expected > 0")
    counts = stored.array("grid_counts", kind="iu", shape=(n,), lower=1)
    periodic = stored.array("grid_periodic", kind="b", shape=(n,))
    try:
        return UniformGrid(origin, eta, counts, tuple(bool(p) for p in periodic))
    except ToolkitError as error:
        raise stored.error("grid_counts", f"does not make a grid ({error})") from None


def _cells(stored: StoredArrays, name: str, grid: UniformGrid) -> np.ndarray:
    cells = stored.array(name, kind="iu", ndim=1, lower=0, upper=grid.num_cells - 1)
    if cells.size > 1 and np.any(np.diff(cells.astype(np.int64)) <= 0):
        raise stored.error(name, "is not strictly increasing (sorted, distinct flat indices)")
    return cells.astype(grid.index_dtype)


def _check_identity_agrees(stored: StoredArrays, field: str, value) -> None:
    recorded = stored.identity.get(field)
    if recorded is not None and recorded != value:
        raise stored.error(field, f"is {value!r} but the header identity says {recorded!r}")


def _plant_identity(stored: StoredArrays) -> dict:
    plant = stored.identity.get("plant")
    if plant is None:
        return {}
    if not isinstance(plant, dict):
        raise FileFormatError(f"{stored.path}: the header's plant identity is not an object",
                              str(stored.path), "__format__")
    return plant


def load_abstraction(path: str | Path) -> Abstraction:
    stored = load_arrays(path, ABSTRACTION_KIND, (FORMAT_VERSION,))
    grid = _grid(stored)
    n = grid.dim
    inputs = stored.array("inputs", ndim=2)
    M = inputs.shape[0]
    tau = stored.real("tau", positive=True)
    _check_identity_agrees(stored, "tau", tau)
    domain_cells = _cells(stored, "domain_cells", grid)
    D = domain_cells.size
    avoid = stored.array("avoid_cells", kind="b", shape=(D,))
    offset = stored.array("post_offset", kind="i", shape=(D * M, n))
    extent = stored.array("post_extent", kind="u", shape=(D * M, n))
    if offset.dtype != np.int16 or extent.dtype != np.uint16:
        raise stored.error("post_offset", f"and post_extent have dtypes {offset.dtype}, "
                                          f"{extent.dtype}; expected int16, uint16")
    offset_min = stored.array("offset_min", kind="i", shape=(n,))
    offset_max = stored.array("offset_max", kind="i", shape=(n,))
    _check_posts(stored, grid, domain_cells, offset, extent, M, offset_min, offset_max)
    transitions = stored.integer("num_transitions", lower=0)
    if transitions != int(np.prod(extent, axis=1, dtype=np.int64).sum()):
        raise stored.error("num_transitions", f"is {transitions}, but the post extents sum to "
                                              "another count")
    return Abstraction(
        grid=grid, inputs=inputs, tau=tau, domain_cells=domain_cells, avoid_cells=avoid,
        post_offset=offset, post_extent=extent,
        radii=stored.array("radii", shape=(M, n), lower=0.0),
        measurement_error=stored.array("measurement_error", shape=(n,), lower=0.0),
        num_transitions=transitions, offset_min=offset_min.astype(np.int64),
        offset_max=offset_max.astype(np.int64), seconds=stored.real("seconds", lower=0.0),
        inter_sample=stored.flag("inter_sample"), plant_identity=_plant_identity(stored))


def _check_posts(stored, grid, domain_cells, offset, extent, M, offset_min, offset_max) -> None:
    """Every non-empty post lies in the grid and within [offset_min, offset_max] of its source."""
    live = extent[:, 0] > 0
    if np.any(extent[live] == 0) or np.any(extent[~live] != 0):
        raise stored.error("post_extent", "mixes empty and non-empty dimensions in one post")
    if np.any(offset[~live] != 0):
        raise stored.error("post_offset", "is not zero on an empty post")
    periodic = np.array(grid.periodic)
    step = 1 << 20
    for start in range(0, domain_cells.size, max(1, step // max(M, 1))):
        cells = slice(start, start + max(1, step // max(M, 1)))
        rows = slice(cells.start * M, cells.stop * M)
        source = np.repeat(grid.flat_to_multi(domain_cells[cells]), M, axis=0)
        keep = live[rows]
        lo = offset[rows][keep].astype(np.int64)
        hi = lo + extent[rows][keep].astype(np.int64) - 1
        if np.any(lo < offset_min) or np.any(hi > offset_max):
            raise stored.error("post_offset", "holds a post outside [offset_min, offset_max]")
        first, last = source[keep] + lo, source[keep] + hi
        outside = ((first < 0) | (last >= grid.counts)) & ~periodic
        if np.any(outside) or np.any(extent[rows][keep][:, periodic] > grid.counts[periodic]):
            raise stored.error("post_offset", "holds a post box outside the grid")


def load_controller(path: str | Path) -> Controller:
    stored = load_arrays(path, CONTROLLER_KIND, (FORMAT_VERSION,))
    grid = _grid(stored)
    specification = stored.text("specification", SPECIFICATIONS)
    _check_identity_agrees(stored, "specification", specification)
    inputs = stored.array("inputs", ndim=2)
    M, m = inputs.shape
    tau = stored.real("tau", positive=True)
    _check_identity_agrees(stored, "tau", tau)
    cells = _cells(stored, "cells", grid)
    W = cells.size
    value = stored.array("value", kind="i", shape=(W,), lower=0)
    index = stored.array("input_index", kind="i", shape=(W,), lower=-1, upper=M - 1)
    columns = stored.integer("allowed_columns", lower=0)
    if columns != M:
        raise stored.error("allowed_columns", f"is {columns}, the controller has {M} inputs")
    packed = stored.array("allowed", kind="u", shape=(W, (M + 7) // 8))
    allowed = np.unpackbits(packed, axis=1, count=M).astype(bool)
    needs_input = np.ones(W, dtype=bool) if specification == "safe" else value > 0
    if specification in STAY_SPECIFICATIONS:
        needs_input[:] = True
    if np.any(index[needs_input] < 0):
        raise stored.error("input_index", "is -1 on a cell that needs an input")
    chosen = np.flatnonzero(index >= 0)
    if not np.all(allowed[chosen, index[chosen]]):
        raise stored.error("allowed", "does not allow a cell's chosen input")
    return Controller(specification, grid, inputs, tau, cells, value.astype(np.int32),
                      index.astype(np.int32), allowed, stored.array("goal_input", shape=(m,)),
                      stored.flag("inter_sample"), _plant_identity(stored))
