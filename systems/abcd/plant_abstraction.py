"""Algorithm 4 for a ``Plant``: growth bound from ``plant.growth_bound_matrix``, f from ``f_batch``.

The growth-bound matrix L(u) must hold on a convex set K' containing every
trajectory piece of duration tau from a domain cell (eq. 4.1.16). By default
K' is the domain's bounding box enlarged in each dimension by tau times the
largest |f_i| over the domain cells' centres and the inputs, plus one cell
(a stated heuristic: it assumes the sampled |f| bounds the speed over tau).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from systems.abcd.abstraction import Abstraction, AbstractionOptions, compute_abstraction
from systems.abcd.grid import UniformGrid
from systems.abcd.growth_bound import GrowthBound, RadiusPost
from systems.abcd.successor import invariant_dimensions
from systems.box import Box
from systems.errors import DimensionError
from systems.plants.plant import Plant

_SPEED_CHUNK = 1 << 18


@dataclass(frozen=True)
class PlantAbstractionOptions:
    """Attributes
    ----------
    abstraction : AbstractionOptions
    disturbance_bound : ndarray (n,), optional
        W of eq. (4.0.1), used in the growth bound (eq. 4.1.15).
    growth_box : Box, optional
        K' for L(u); default as in the module docstring.
    radius_post : callable, optional
        A user growth bound instead of the plant's L(u).
    """

    abstraction: AbstractionOptions
    disturbance_bound: np.ndarray | None = None
    growth_box: Box | None = None
    radius_post: RadiusPost | None = None


def abstract_plant(plant: Plant, grid: UniformGrid, input_grid: UniformGrid,
                   options: PlantAbstractionOptions, domain: np.ndarray | None = None,
                   avoid: np.ndarray | None = None, progress=None) -> Abstraction:
    """F2 of ``plant`` on ``grid`` (domain, avoid masks as in ``compute_abstraction``)."""
    if grid.dim != plant.n or input_grid.dim != plant.m:
        raise DimensionError(f"abstract_plant: grid has dimension {grid.dim} and input grid "
                             f"{input_grid.dim}; {plant.name} has n = {plant.n}, m = {plant.m}")
    inputs = input_grid.centers()
    if options.radius_post is not None:
        growth = GrowthBound(radius_post=options.radius_post)
    else:
        box = options.growth_box
        if box is None:
            box = default_growth_box(plant, grid, inputs, options.abstraction.tau, domain)
        growth = GrowthBound(matrix=plant.growth_bound_matrix, box=box,
                             disturbance_bound=options.disturbance_bound)
    return compute_abstraction(plant.f_batch, grid, inputs, growth, options.abstraction,
                               domain=domain, avoid=avoid,
                               invariant_dims=invariant_dimensions(plant), progress=progress)


def default_growth_box(plant: Plant, grid: UniformGrid, inputs: np.ndarray, tau: float,
                       domain: np.ndarray | None) -> Box:
    """The domain's bounding box enlarged by tau * max |f| + eta (see module docstring)."""
    cells = np.arange(grid.num_cells) if domain is None else np.flatnonzero(domain)
    multi = grid.flat_to_multi(cells)
    lower = grid.origin + multi.min(axis=0) * grid.eta - 0.5 * grid.eta
    upper = grid.origin + multi.max(axis=0) * grid.eta + 0.5 * grid.eta
    # f does not depend on the invariant dimensions: one centre per class suffices (exact).
    free = [j for j in range(grid.dim) if j not in invariant_dimensions(plant)]
    centers = grid.origin + multi * grid.eta
    if free:
        _, first_of_class = np.unique(multi[:, free], axis=0, return_index=True)
        centers = centers[first_of_class]
    else:
        centers = centers[:1]
    speed = np.zeros(grid.dim)
    M = inputs.shape[0]
    step = max(1, _SPEED_CHUNK // M)
    for first in range(0, centers.shape[0], step):
        x = centers[first:first + step]
        X = np.repeat(x, M, axis=0)
        U = np.tile(inputs, (x.shape[0], 1))
        speed = np.maximum(speed, np.max(np.abs(plant.f_batch(X, U)), axis=0))
    margin = tau * speed + grid.eta
    return Box(lower - margin, upper + margin)
