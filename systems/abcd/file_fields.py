"""The fields every abcd file holds: the grid, sorted cell indices, the header's identity.

The header's identity records what a file was made for: the plant
(``Plant.identity()``, or None when it was built from a bare vector field),
the grid, the number of inputs, tau, and whatever the kind adds (the
controller's specification). These readers check each field as it is read and
raise one :class:`~systems.errors.FileFormatError` naming the file and the
field (``systems.fileformat``).
"""

from __future__ import annotations

import numpy as np

from systems.abcd.grid import UniformGrid
from systems.errors import FileFormatError, ToolkitError
from systems.fileformat import StoredArrays

FORMAT_VERSION = 1
"""Format version of the abstraction and controller files."""

GRID_MEMBERS = {"grid_origin": 1, "grid_eta": 1, "grid_counts": 1, "grid_periodic": 1}
"""The grid's members in every abcd file and their numbers of dimensions."""


def grid_identity(grid: UniformGrid) -> dict:
    """The grid as plain JSON data (part of every file's identity)."""
    return {"origin": grid.origin.tolist(), "eta": grid.eta.tolist(),
            "counts": grid.counts.tolist(), "periodic": list(grid.periodic)}


def file_identity(plant_identity: dict, grid: UniformGrid, inputs: np.ndarray, tau: float,
                  **extra) -> dict:
    """The header's identity: plant, grid, number of inputs, tau, then ``extra``."""
    return {"plant": plant_identity or None, "grid": grid_identity(grid),
            "num_inputs": int(inputs.shape[0]), "tau": float(tau), **extra}


def read_grid(stored: StoredArrays) -> UniformGrid:
    """The grid stored as ``grid_origin``, ``grid_eta``, ``grid_counts``, ``grid_periodic``."""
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


def read_cells(stored: StoredArrays, name: str, grid: UniformGrid) -> np.ndarray:
    """Flat cell indices inside the grid, strictly increasing, in ``grid.index_dtype``."""
    cells = stored.array(name, kind="iu", ndim=1, lower=0, upper=grid.num_cells - 1)
    if cells.size > 1 and np.any(np.diff(cells.astype(np.int64)) <= 0):
        raise stored.error(name, "is not strictly increasing (sorted, distinct flat indices)")
    return cells.astype(grid.index_dtype)


def check_identity_agrees(stored: StoredArrays, field: str, value) -> None:
    """Refuse a stored field that contradicts the header's identity."""
    recorded = stored.identity.get(field)
    if recorded is not None and recorded != value:
        raise stored.error(field, f"is {value!r} but the header identity says {recorded!r}")


def read_plant_identity(stored: StoredArrays) -> dict:
    """The header's plant identity ({} when the file was made without a plant)."""
    plant = stored.identity.get("plant")
    if plant is None:
        return {}
    if not isinstance(plant, dict):
        raise FileFormatError(f"{stored.path}: the header's plant identity is not an object",
                              str(stored.path), "__format__")
    return plant
