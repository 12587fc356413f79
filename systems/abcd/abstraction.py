r"""The transition relation F2 of the finite abstraction, by Algorithm 4 (paper, Section 4.1.2).

For every domain cell x2 = c + [-eta/2, eta/2] and input u:

    r' = beta(eta/2 + z, u),   c' = phi(tau, c, u),
    F2(x2, u) = {cells meeting c' + [-r' - z, r' + z]}   if all of them are in the domain,
              = empty                                   otherwise (or if x2 is in the avoid set).

z is SCOTS's measurement error, eta / 1e10 by default, a guard against
rounding (SCOTS v0.2 ``Abstraction::compute_gb``). Post cells follow SCOTS:
the post is out of the domain when ``left <= first - eta/2`` or
``right >= last + eta/2``; its index range is
``floor((left - first + eta/2) / eta) .. floor((right - first + eta/2) / eta)``.

Storage: F2(x2, u) is always an index box, so instead of SCOTS's explicit
predecessor lists (4 bytes per transition plus 16 bytes per (cell, input)) we
keep, per (cell, input), the box's lower corner relative to the source cell
(int16 per dimension) and its extent (uint16 per dimension; all zero for the
empty set): 4 n bytes per (cell, input) whatever the number of transitions
(SCOTS's vehicle: 12 bytes per pair, 1.5 bytes per transition).
Pairs are numbered ``cell * M + input`` (SCOTS's ``i * M + j``) over the
sorted list of domain cells.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from systems.abcd.boxcount import BoxCounter
from systems.abcd.grid import UniformGrid
from systems.abcd.growth_bound import GrowthBound
from systems.abcd.posts import exact_post_boxes, invariant_table, store_exact, table_posts
from systems.abcd.successor import BatchVectorField, successor_displacements
from systems.errors import DimensionError, MemoryLimitError, ParameterError

_log = logging.getLogger(__name__)

ProgressCallback = Callable[[str, int, int], None]

BYTES_PER_PAIR_PER_DIM = 4
"""int16 lower-corner offset + uint16 extent, per dimension, per (cell, input)."""

_TEMPORARY_FLOATS_PER_PAIR_DIM = 14
"""Peak float64 temporaries of one chunk (RK4 stages, post bounds), per pair and dimension."""


@dataclass(frozen=True)
class AbstractionOptions:
    """Options of Algorithm 4.

    Attributes
    ----------
    tau : float
        Sampling time (> 0).
    substeps : int
        RK4 steps per tau for the nominal successor (SCOTS's vehicle: 10).
    measurement_error : ndarray (n,), optional
        z; default eta / 1e10 (SCOTS's rounding guard).
    use_translation_invariance : bool
        Integrate only one representative per class of cells that differ in
        dimensions f does not depend on (exact, see ``successor``).
    chunk_pairs : int
        (cell, input) pairs processed at once; bounds the temporaries.
    memory_limit_bytes : int, optional
        Refuse problems whose estimated footprint exceeds it; default 80 % of
        the memory available now.
    """

    tau: float
    substeps: int = 10
    measurement_error: np.ndarray | None = None
    use_translation_invariance: bool = True
    chunk_pairs: int = 1 << 19
    memory_limit_bytes: int | None = None

    def __post_init__(self):
        if not self.tau > 0:
            raise ParameterError(f"AbstractionOptions.tau must be > 0, got {self.tau}")
        if int(self.substeps) < 1:
            raise ParameterError(f"AbstractionOptions.substeps must be >= 1, got {self.substeps}")
        if int(self.chunk_pairs) < 1:
            raise ParameterError("AbstractionOptions.chunk_pairs must be >= 1")


@dataclass(frozen=True)
class Abstraction:
    """The finite system S2 = (X2, U2, F2) with F2 stored as index boxes.

    Attributes
    ----------
    grid : UniformGrid
        The state grid; ``domain_cells`` are the cells of X2-bar.
    inputs : ndarray (M, m)
        The input alphabet U2.
    tau : float
    domain_cells : ndarray of int64 (D,)
        Sorted flat indices of the domain cells.
    avoid_cells : ndarray of bool (D,)
        Domain cells whose transitions were emptied (avoid set).
    post_offset : ndarray of int16 (D * M, n)
        Lower post cell minus source cell (multi-index) of pair ``cell * M + input``.
    post_extent : ndarray of uint16 (D * M, n)
        Post cells per dimension; a zero row is F2 = empty.
    radii : ndarray (M, n)
        The growth bound r' = beta(eta/2 + z, u) of each input.
    measurement_error : ndarray (n,)
    num_transitions : int
        Sum over pairs of |F2(x2, u)|.
    offset_min, offset_max : ndarray of int64 (n,)
        Smallest lower offset and largest upper offset over non-empty posts.
    seconds : float
        Wall time of the computation.
    """

    grid: UniformGrid
    inputs: np.ndarray
    tau: float
    domain_cells: np.ndarray
    avoid_cells: np.ndarray
    post_offset: np.ndarray
    post_extent: np.ndarray
    radii: np.ndarray
    measurement_error: np.ndarray
    num_transitions: int
    offset_min: np.ndarray
    offset_max: np.ndarray
    seconds: float

    @property
    def num_cells(self) -> int:
        return int(self.domain_cells.size)

    @property
    def num_inputs(self) -> int:
        return int(self.inputs.shape[0])

    @property
    def valid_pairs(self) -> np.ndarray:
        """(D * M,) bool: F2(x2, u) non-empty."""
        return self.post_extent[:, 0] > 0

    @property
    def storage_bytes(self) -> int:
        return int(self.post_offset.nbytes + self.post_extent.nbytes + self.domain_cells.nbytes)

    @property
    def bytes_per_transition(self) -> float:
        return self.storage_bytes / max(self.num_transitions, 1)

    def domain_mask(self) -> np.ndarray:
        """(num grid cells,) bool: the domain X2-bar."""
        mask = np.zeros(self.grid.num_cells, dtype=bool)
        mask[self.domain_cells] = True
        return mask

    def local_index(self, flat) -> np.ndarray:
        """Position in ``domain_cells`` of grid cells (N,); -1 where not in the domain."""
        flat = np.asarray(flat, dtype=np.int64).reshape(-1)
        pos = np.searchsorted(self.domain_cells, flat)
        pos = np.minimum(pos, self.num_cells - 1)
        return np.where(self.domain_cells[pos] == flat, pos, -1)

    def post_box(self, local_cells, input_index) -> tuple[np.ndarray, np.ndarray]:
        """(lower multi-index, extent) of F2 for domain cells (N,) under inputs (N,)."""
        rows = np.asarray(local_cells, dtype=np.int64) * self.num_inputs + np.asarray(
            input_index, dtype=np.int64)
        source = self.grid.flat_to_multi(self.domain_cells[np.asarray(local_cells)])
        return source + self.post_offset[rows], self.post_extent[rows].astype(np.int64)

    def post_cells(self, local_cell: int, input_index: int) -> np.ndarray:
        """Flat grid indices of F2(x2, u), sorted (empty array for the empty set)."""
        lo, ext = self.post_box([local_cell], [input_index])
        if ext[0, 0] == 0:
            return np.zeros(0, dtype=np.int64)
        axes = [np.arange(lo[0, j], lo[0, j] + ext[0, j]) for j in range(self.grid.dim)]
        multi = np.stack([a.reshape(-1) for a in np.meshgrid(*axes, indexing="ij")], axis=1)
        return np.sort(self.grid.multi_to_flat(multi))

    _ARRAYS = ("inputs", "domain_cells", "avoid_cells", "post_offset", "post_extent", "radii",
               "measurement_error", "offset_min", "offset_max")

    def save(self, path: str | Path) -> Path:
        """Write to ``.npz`` (plain arrays, no pickle), so synthesis can rerun from it."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {name: getattr(self, name) for name in self._ARRAYS}
        np.savez(path, tau=np.array(self.tau), num_transitions=np.array(self.num_transitions),
                 seconds=np.array(self.seconds), **arrays, **self.grid.as_arrays("grid"))
        return path if path.suffix == ".npz" else path.with_suffix(path.suffix + ".npz")

    @classmethod
    def load(cls, path: str | Path) -> Abstraction:
        with np.load(Path(path), allow_pickle=False) as data:
            missing = [k for k in (*cls._ARRAYS, "tau", "grid_origin") if k not in data]
            if missing:
                raise ParameterError(f"Abstraction.load: {path} lacks {missing}")
            return cls(grid=UniformGrid.from_arrays(data, "grid"), inputs=data["inputs"],
                       tau=float(data["tau"]), domain_cells=data["domain_cells"],
                       avoid_cells=data["avoid_cells"], post_offset=data["post_offset"],
                       post_extent=data["post_extent"], radii=data["radii"],
                       measurement_error=data["measurement_error"],
                       num_transitions=int(data["num_transitions"]),
                       offset_min=data["offset_min"], offset_max=data["offset_max"],
                       seconds=float(data["seconds"]))


def available_memory_bytes() -> int:
    """MemAvailable from /proc/meminfo (Linux), else physical memory."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return int(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))


def estimate_bytes(num_cells: int, num_inputs: int, dim: int, grid_cells: int,
                   chunk_pairs: int) -> int:
    """Footprint of ``compute_abstraction``: the stored boxes plus one chunk's temporaries."""
    pairs = num_cells * num_inputs
    stored = pairs * dim * BYTES_PER_PAIR_PER_DIM + num_cells * 9 + grid_cells * 9
    chunk = min(pairs, chunk_pairs) * dim * 8 * _TEMPORARY_FLOATS_PER_PAIR_DIM
    return int(stored + chunk)


def compute_abstraction(vector_field: BatchVectorField, grid: UniformGrid, inputs: np.ndarray,
                        growth_bound: GrowthBound, options: AbstractionOptions, *,
                        domain: np.ndarray | None = None, avoid: np.ndarray | None = None,
                        invariant_dims: tuple[int, ...] = (),
                        progress: ProgressCallback | None = None) -> Abstraction:
    """Algorithm 4: F2 over the domain cells of ``grid`` for the input alphabet ``inputs``.

    Parameters
    ----------
    vector_field : callable
        f(X (N, n), U (N, m)) -> (N, n), vectorized (``plant.f_batch``).
    grid : UniformGrid
    inputs : ndarray (M, m)
    growth_bound : GrowthBound
    options : AbstractionOptions
    domain : ndarray of bool (num grid cells,), optional
        X2-bar; default every cell. Posts leaving it give F2 = empty.
    avoid : ndarray of bool (num grid cells,), optional
        Source cells whose F2 is emptied (reach-avoid, as SCOTS's ``avoid``).
    invariant_dims : tuple of int
        Dimensions f does not depend on (``successor.invariant_dimensions``).

    Raises
    ------
    MemoryLimitError
        Before allocating, if the estimate exceeds ``options.memory_limit_bytes``.
    """
    start = time.perf_counter()
    n = grid.dim
    inputs = np.atleast_2d(np.asarray(inputs, dtype=float))
    M = inputs.shape[0]
    domain_mask = _cell_mask(domain, grid, "domain", default=True)
    avoid_mask = _cell_mask(avoid, grid, "avoid", default=False)
    domain_cells = np.flatnonzero(domain_mask).astype(np.int64)
    D = domain_cells.size
    if D == 0:
        raise ParameterError("compute_abstraction: the domain has no cell")
    _check_memory(D, M, n, grid.num_cells, options)
    z = _measurement_error(options, grid)
    radii = growth_bound.radii(0.5 * grid.eta + z, inputs, options.tau)
    if radii.shape != (M, n):
        raise DimensionError(f"compute_abstraction: radii have shape {radii.shape}, need "
                             f"({M}, {n})")
    invariant = tuple(sorted(set(int(j) for j in invariant_dims)))
    if any(j < 0 or j >= n for j in invariant):
        raise DimensionError(f"compute_abstraction: invariant_dims {invariant} outside 0..{n - 1}")
    spread = radii + z
    table = None
    if options.use_translation_invariance and invariant:
        table = invariant_table(vector_field, grid, domain_cells, inputs, invariant, spread,
                                 options)
    counter = None if domain_mask.all() else BoxCounter(grid, ~domain_mask, grid.counts)
    offset = np.zeros((D * M, n), dtype=np.int16)
    extent = np.zeros((D * M, n), dtype=np.uint16)
    stats = _Stats(n)
    cells_per_chunk = max(1, int(options.chunk_pairs) // M)
    work = _Work(vector_field, grid, inputs, domain_cells, avoid_mask, counter, table, spread,
                 options, offset, extent, stats)
    for first in range(0, D, cells_per_chunk):
        local = np.arange(first, min(first + cells_per_chunk, D))
        work.fill(local)
        if progress is not None:
            progress("abstraction", int(local[-1] + 1), D)
    seconds = time.perf_counter() - start
    _log.info("abstraction: %d cells x %d inputs, %d transitions, %.2f s", D, M,
              stats.transitions, seconds)
    return Abstraction(grid=grid, inputs=inputs, tau=float(options.tau), domain_cells=domain_cells,
                       avoid_cells=avoid_mask[domain_cells], post_offset=offset,
                       post_extent=extent, radii=radii, measurement_error=z,
                       num_transitions=int(stats.transitions), offset_min=stats.offset_min,
                       offset_max=stats.offset_max, seconds=seconds)


@dataclass
class _Work:
    """What every chunk of Algorithm 4 needs, and where it writes."""

    vector_field: BatchVectorField
    grid: UniformGrid
    inputs: np.ndarray
    domain_cells: np.ndarray
    avoid_mask: np.ndarray
    counter: BoxCounter | None
    table: tuple | None
    spread: np.ndarray
    options: AbstractionOptions
    offset: np.ndarray
    extent: np.ndarray
    stats: _Stats

    def fill(self, local: np.ndarray) -> None:
        """Lines 2-9 of Algorithm 4 for the domain cells ``local`` and every input."""
        grid, M, n = self.grid, self.inputs.shape[0], self.grid.dim
        k = grid.flat_to_multi(self.domain_cells[local])
        centers = grid.origin + k * grid.eta
        rows = slice(local[0] * M, (local[-1] + 1) * M)
        off = self.offset[rows].reshape(local.size, M, n)
        ext = self.extent[rows].reshape(local.size, M, n)
        if self.table is not None:
            table_posts(self.table, grid, local, k, centers, self.spread, off, ext, self.stats,
                        self.vector_field, self.inputs, self.options)
        else:
            displacement = successor_displacements(
                self.vector_field, centers, self.inputs, self.options.tau, self.options.substeps,
                self.options.chunk_pairs)
            lo, e = exact_post_boxes(grid, centers, displacement, self.spread)
            store_exact(off, ext, lo - k[:, None, :], e, self.stats)
        ext[self.avoid_mask[self.domain_cells[local]]] = 0
        if self.counter is not None:
            _drop_posts_leaving(self.counter, grid, off + k[:, None, :], ext)
        off[ext[:, :, 0] == 0] = 0
        self.stats.transitions += int(np.prod(ext, axis=2, dtype=np.int64).sum())


class _Stats:
    def __init__(self, n: int):
        self.transitions = 0
        self.offset_min = np.zeros(n, dtype=np.int64)
        self.offset_max = np.zeros(n, dtype=np.int64)


def _cell_mask(mask, grid: UniformGrid, name: str, default: bool) -> np.ndarray:
    if mask is None:
        return np.full(grid.num_cells, default, dtype=bool)
    mask = np.asarray(mask)
    if mask.dtype != bool or mask.shape != (grid.num_cells,):
        raise DimensionError(f"compute_abstraction: {name} must be a bool mask of shape "
                             f"({grid.num_cells},), got {mask.dtype} {mask.shape}")
    return mask


def _measurement_error(options: AbstractionOptions, grid: UniformGrid) -> np.ndarray:
    if options.measurement_error is None:
        return grid.eta / 1e10
    z = np.asarray(options.measurement_error, dtype=float).reshape(-1)
    if z.shape != (grid.dim,) or np.any(~(z >= 0)):
        raise ParameterError(f"AbstractionOptions.measurement_error must be (n,) >= 0, got {z}")
    return z


def _check_memory(D: int, M: int, n: int, grid_cells: int, options: AbstractionOptions) -> None:
    limit = options.memory_limit_bytes
    limit = int(0.8 * available_memory_bytes()) if limit is None else int(limit)
    need = estimate_bytes(D, M, n, grid_cells, int(options.chunk_pairs))
    if need > limit:
        raise MemoryLimitError(
            f"compute_abstraction: {D} cells x {M} inputs need about {need / 2**20:.0f} MiB "
            f"({BYTES_PER_PAIR_PER_DIM * n} bytes per (cell, input)), more than the limit "
            f"{limit / 2**20:.0f} MiB; coarsen eta, shrink the domain (a tube) or the inputs",
            required_bytes=need, limit_bytes=limit)


def _drop_posts_leaving(counter: BoxCounter, grid: UniformGrid, lo, ext) -> None:
    """Empty the posts that meet a cell outside the domain (Algorithm 4, line 6)."""
    flat_ext = ext.reshape(-1, grid.dim)
    live = np.flatnonzero(flat_ext[:, 0] > 0)
    if live.size == 0:
        return
    lower = lo.reshape(-1, grid.dim)[live]
    periodic = np.array(grid.periodic)
    lower[:, periodic] %= grid.counts[periodic]
    outside = counter.count(lower, flat_ext[live]) > 0
    flat_ext[live[outside]] = 0
