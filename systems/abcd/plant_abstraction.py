"""Algorithm 4 for a ``Plant``: growth bound from ``plant.growth_bound_matrix``, f from ``f_batch``.

The growth-bound matrix L(u) must hold on a convex set K' containing every
trajectory piece of duration tau from a domain cell (eq. 4.1.16). By default
K' is the domain's bounding box enlarged in each dimension by tau times the
largest |f_i| over the domain cells' centres and the inputs, plus one cell
(a stated heuristic: it assumes the sampled |f| bounds the speed over tau).

The memory the abstraction needs is checked before anything is computed
(the default K' alone evaluates f at every domain cell), and the result
records the plant's identity, so a controller made from it refuses to drive
another plant.
"""

from __future__ import annotations

from concurrent.futures import Executor
from dataclasses import dataclass, replace

import numpy as np

from systems.abcd.abstraction import (
    Abstraction,
    AbstractionOptions,
    check_abstraction_size,
    compute_abstraction,
)
from systems.abcd.cells import cell_set
from systems.abcd.grid import UniformGrid
from systems.abcd.growth_bound import GrowthBound, RadiusPost
from systems.abcd.kernels.compiled_field import CompiledField
from systems.abcd.memory import memory_limit, refuse_if_over
from systems.abcd.successor import invariant_dimensions
from systems.box import Box
from systems.errors import DimensionError, GrowthBoundError, ParameterError, ParameterTypeError
from systems.plants.plant import Plant
from systems.validation import finite_array, instance_of

_SPEED_CHUNK = 1 << 18


@dataclass(frozen=True)
class PlantAbstractionOptions:
    """Attributes
    ----------
    abstraction : AbstractionOptions
    disturbance_bound : ndarray (n,), optional
        W of eq. (4.0.1), finite and >= 0, used in the growth bound (eq. 4.1.15).
    growth_box : Box, optional
        K' for L(u); default as in the module docstring.
    radius_post : callable, optional
        A user growth bound instead of the plant's L(u).
    """

    abstraction: AbstractionOptions
    disturbance_bound: np.ndarray | None = None
    growth_box: Box | None = None
    radius_post: RadiusPost | None = None

    def __post_init__(self):
        instance_of(self.abstraction, "PlantAbstractionOptions.abstraction", AbstractionOptions)
        if self.disturbance_bound is not None:
            w = finite_array(self.disturbance_bound,
                             "PlantAbstractionOptions.disturbance_bound").reshape(-1)
            if np.any(w < 0):
                raise ParameterError(f"PlantAbstractionOptions.disturbance_bound must be >= 0, "
                                     f"got {w.tolist()}")
            object.__setattr__(self, "disturbance_bound", w)
        if self.growth_box is not None:
            instance_of(self.growth_box, "PlantAbstractionOptions.growth_box", Box)
        if self.radius_post is not None and not callable(self.radius_post):
            raise ParameterTypeError("PlantAbstractionOptions.radius_post must be callable")


def abstract_plant(plant: Plant, grid: UniformGrid, input_grid: UniformGrid,
                   options: PlantAbstractionOptions, domain=None, avoid=None,
                   progress=None, executor: Executor | None = None) -> Abstraction:
    """F2 of ``plant`` on ``grid`` (domain, avoid, executor as in ``compute_abstraction``).

    The vector field is handed over as a ``CompiledField`` (``plant.f_batch``
    with the plant's compiled kernel), so the generic path runs compiled unless
    ``AbstractionOptions.kernel`` says "numpy". Raises MemoryLimitError before
    any work if the problem does not fit. A numeric-route plant (a MultibodyPlant evaluated
    by Drake) has no symbolic Jacobian to derive L(u) from: without a hand-written growth
    bound (or ``radius_post``) it is refused with GrowthBoundError; with one, f comes from
    ``plant.f_batch`` (Drake, point by point) and the bound is used unchecked.
    """
    instance_of(plant, "abstract_plant: plant", Plant)
    instance_of(grid, "abstract_plant: grid", UniformGrid)
    instance_of(input_grid, "abstract_plant: input_grid", UniformGrid)
    instance_of(options, "abstract_plant: options", PlantAbstractionOptions)
    if grid.dim != plant.n or input_grid.dim != plant.m:
        raise DimensionError(f"abstract_plant: grid has dimension {grid.dim} and input grid "
                             f"{input_grid.dim}; {plant.name} has n = {plant.n}, m = {plant.m}")
    if options.disturbance_bound is not None and options.disturbance_bound.shape != (plant.n,):
        raise DimensionError(f"abstract_plant: disturbance_bound has shape "
                             f"{options.disturbance_bound.shape}, {plant.name} has n = {plant.n}")
    numeric = plant.route == "numeric"
    if numeric and options.radius_post is None and not plant.has_growth_bound:
        raise GrowthBoundError(
            f"abstract_plant: {plant.name} is on the numeric route (Drake evaluates its "
            "MultibodyPlant), so no sound growth bound L(u) can be derived from a symbolic "
            "Jacobian; pass a hand-written one (Plant.from_multibody(..., growth_bound=L), L(u, "
            "box) an (n, n) matrix satisfying eq. (4.1.16)) or PlantAbstractionOptions("
            "radius_post=...)")
    invariant = invariant_dimensions(plant)
    if options.radius_post is not None:
        growth = GrowthBound(radius_post=options.radius_post)
    else:
        growth = GrowthBound(matrix=plant.growth_bound_matrix, box=options.growth_box,
                             disturbance_bound=options.disturbance_bound)
    # Refuse first: the input alphabet and the default growth box are the first big costs.
    _refuse_if_inputs_too_many(input_grid, grid, options.abstraction)
    inputs = input_grid.centers()
    field = (plant.f_batch if options.abstraction.kernel == "numpy" or numeric
             else CompiledField(plant))
    check_abstraction_size(field, grid, inputs, growth, options.abstraction, domain, avoid,
                           invariant, executor)
    if options.radius_post is None and options.growth_box is None:
        box = default_growth_box(plant, grid, inputs, options.abstraction.tau, domain)
        growth = replace(growth, box=box)
    if options.radius_post is None and plant.has_growth_bound and not numeric:
        # A hand-written L(u) may be unsound: set it beside the derived one and warn.
        plant.check_growth_bound(growth.box, inputs)
    abstraction = compute_abstraction(field, grid, inputs, growth, options.abstraction,
                                      domain=domain, avoid=avoid, invariant_dims=invariant,
                                      progress=progress, executor=executor)
    return replace(abstraction, plant_identity=plant.identity())


def _refuse_if_inputs_too_many(input_grid: UniformGrid, grid: UniformGrid,
                               options: AbstractionOptions) -> None:
    """The input alphabet alone (M x m floats) is allocated before the main estimate."""
    refuse_if_over(input_grid.num_cells * (input_grid.dim * 8 + 4 * grid.dim),
                   memory_limit(options.memory_limit_bytes),
                   f"abstract_plant: an input alphabet of {input_grid.num_cells:,} inputs",
                   "coarsen the input grid")


def default_growth_box(plant: Plant, grid: UniformGrid, inputs: np.ndarray, tau: float,
                       domain) -> Box:
    """The domain's bounding box enlarged by tau * max |f| + eta (see module docstring)."""
    cells = cell_set(grid, domain, "default_growth_box: domain", True)
    lo, hi = cells.window()
    lower = grid.origin + lo * grid.eta - 0.5 * grid.eta
    upper = grid.origin + hi * grid.eta + 0.5 * grid.eta
    # f does not depend on the invariant dimensions: one centre per class suffices (exact).
    invariant = invariant_dimensions(plant)
    free = [j for j in range(grid.dim) if j not in invariant]
    M = inputs.shape[0]
    speed = np.zeros(grid.dim)
    for x in _speed_points(grid, cells, free, max(1, _SPEED_CHUNK // M)):
        X = np.repeat(x, M, axis=0)
        U = np.tile(inputs, (x.shape[0], 1))
        speed = np.maximum(speed, np.max(np.abs(plant.f_batch(X, U)), axis=0))
    margin = tau * speed + grid.eta
    return Box(lower - margin, upper + margin)


def _speed_points(grid: UniformGrid, cells, free: list[int], chunk: int):
    """Blocks of points, one per class of domain cells that agree in the ``free`` dimensions."""
    if not free:
        yield grid.origin[None, :].copy()
        return
    counts = grid.counts[free]
    classes = int(np.prod(counts, dtype=float))
    if len(free) == grid.dim or classes > _SPEED_CHUNK * 64:
        for flat in cells.chunks(chunk):
            multi = grid.flat_to_multi(flat)
            if len(free) < grid.dim:
                multi = np.unique(multi[:, free], axis=0)
                x = np.zeros((multi.shape[0], grid.dim))
                x[:, free] = grid.origin[free] + multi * grid.eta[free]
                yield x
            else:
                yield grid.origin + multi * grid.eta
        return
    strides = np.concatenate([[1], np.cumprod(counts[:-1])]).astype(np.int64)
    seen = np.zeros(classes, dtype=bool)
    for flat in cells.chunks():
        seen[grid.flat_to_multi(flat)[:, free] @ strides] = True
    keys = np.flatnonzero(seen)
    for start in range(0, keys.size, chunk):
        multi = (keys[start:start + chunk, None] // strides) % counts
        x = np.zeros((multi.shape[0], grid.dim))
        x[:, free] = grid.origin[free] + multi * grid.eta[free]
        yield x
