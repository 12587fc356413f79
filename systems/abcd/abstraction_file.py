"""The abstraction file: kind ``"abcd_abstraction"``, format version 1, every field checked.

Plain arrays only (``systems.fileformat``): :func:`write_abstraction_file`
takes the fields of an ``Abstraction`` by name and :func:`read_abstraction_file`
returns them, checked -- dtype, shape, consistency of the shapes with each
other, index ranges (cells inside the grid and sorted, post boxes inside the
grid and within [offset_min, offset_max] of their source), finiteness, tau > 0,
the transition count -- so ``Abstraction.load`` builds the object from them and
a damaged file never reaches a synthesis. A refusal is one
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
from systems.fileformat import load_arrays, save_arrays

ABSTRACTION_KIND = "abcd_abstraction"
"""The ``kind`` in the header of an abstraction file."""

_ARRAYS = ("inputs", "domain_cells", "avoid_cells", "post_offset", "post_extent", "radii",
           "measurement_error", "offset_min", "offset_max")
MEMBERS = (dict(zip(_ARRAYS, (2, 1, 1, 2, 2, 2, 1, 1, 1), strict=True))
           | dict.fromkeys(("tau", "num_transitions", "seconds", "inter_sample"), 0) | GRID_MEMBERS)
"""The members of an abstraction file and their numbers of dimensions (the only ones read)."""


def write_abstraction_file(path: str | Path, fields: Mapping) -> Path:
    """Write an abstraction's fields (``Abstraction`` attribute names) to ``path``."""
    grid = fields["grid"]
    arrays = {name: fields[name] for name in _ARRAYS}
    arrays.update(tau=np.array(fields["tau"]),
                  num_transitions=np.array(fields["num_transitions"]),
                  seconds=np.array(fields["seconds"]),
                  inter_sample=np.array(fields["inter_sample"]), **grid.as_arrays("grid"))
    return save_arrays(path, ABSTRACTION_KIND, FORMAT_VERSION, arrays,
                       file_identity(fields["plant_identity"], grid, fields["inputs"],
                                     fields["tau"], inter_sample=bool(fields["inter_sample"])))


def read_abstraction_file(path: str | Path) -> dict:
    """The checked fields of an abstraction file, as ``Abstraction``'s keyword arguments."""
    stored = load_arrays(path, ABSTRACTION_KIND, (FORMAT_VERSION,), MEMBERS)
    grid = read_grid(stored)
    n = grid.dim
    inputs = stored.array("inputs", ndim=2)
    M = inputs.shape[0]
    tau = stored.real("tau", positive=True)
    check_identity_agrees(stored, "tau", tau)
    domain_cells = read_cells(stored, "domain_cells", grid)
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
    return dict(
        grid=grid, inputs=inputs, tau=tau, domain_cells=domain_cells, avoid_cells=avoid,
        post_offset=offset, post_extent=extent,
        radii=stored.array("radii", shape=(M, n), lower=0.0),
        measurement_error=stored.array("measurement_error", shape=(n,), lower=0.0),
        num_transitions=transitions, offset_min=offset_min.astype(np.int64),
        offset_max=offset_max.astype(np.int64), seconds=stored.real("seconds", lower=0.0),
        inter_sample=stored.flag("inter_sample"), plant_identity=read_plant_identity(stored))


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
