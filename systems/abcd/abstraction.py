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

With ``inter_sample=True`` a pair is also emptied when its reach set over the
whole interval [0, tau] (``between_samples``) could meet the avoid set or
leave the domain, so those sets hold for all t, not only at the samples.

Storage: F2(x2, u) is always an index box, so instead of SCOTS's explicit
predecessor lists (4 bytes per transition plus 16 bytes per (cell, input)) we
keep, per (cell, input), the box's lower corner relative to the source cell
(int16 per dimension) and its extent (uint16 per dimension; all zero for the
empty set): 4 n bytes per (cell, input) whatever the number of transitions.
Pairs are numbered ``cell * M + input`` (SCOTS's ``i * M + j``) over the
sorted list of domain cells. The memory needed is estimated, and a problem
that does not fit refused with MemoryLimitError, before anything proportional
to the cells is allocated (``memory``).

How the posts are computed (``AbstractionOptions.kernel``; all give the same
transitions pair for pair): the translation-invariance table where f ignores
some dimensions (``posts``), else the compiled kernel
(``kernels.compiled_field``: successor, growth-bound spread and post box per
(cell, input) in numba, parallel over cells, the plant's f compiled from its
Expressions) or the vectorized numpy path. The chunks of cells are pure tasks
(``abstraction_chunk``) that any ``concurrent.futures.Executor`` can run
(``distribute``).
"""

from __future__ import annotations

import logging
import time
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from systems.abcd.abstraction_chunk import ChunkWork, Stats
from systems.abcd.abstraction_file import read_abstraction_file, write_abstraction_file
from systems.abcd.cells import CellSet, cell_set
from systems.abcd.distribute import IN_FLIGHT, fill_on_executor
from systems.abcd.grid import UniformGrid
from systems.abcd.growth_bound import GrowthBound
from systems.abcd.kernels.compiled_field import CompiledField
from systems.abcd.memory import (
    BYTES_PER_PAIR_PER_DIM,
    abstraction_bytes,
    memory_limit,
    refuse_if_over,
)
from systems.abcd.posts import invariant_table
from systems.abcd.region import DomainRegion
from systems.abcd.successor import BatchVectorField
from systems.errors import DimensionError, ParameterError, ParameterTypeError
from systems.progress import ProgressCallback
from systems.validation import (
    finite_array,
    instance_of,
    one_of,
    positive_integer,
    positive_real,
)

_log = logging.getLogger(__name__)

KERNELS = ("auto", "compiled", "numpy")
"""``AbstractionOptions.kernel`` values."""

AUTO_COMPILED_PAIRS = 1 << 20
"""``kernel="auto"`` compiles the kernel from this many (cell, input) pairs on."""


@dataclass(frozen=True)
class AbstractionOptions:
    """Options of Algorithm 4.

    Attributes
    ----------
    tau : float
        Sampling time (finite, > 0).
    substeps : int
        RK4 steps per tau for the nominal successor (SCOTS's vehicle: 10).
    measurement_error : ndarray (n,), optional
        z >= 0; default eta / 1e10 (SCOTS's rounding guard).
    use_translation_invariance : bool
        Integrate only one representative per class of cells that differ in
        dimensions f does not depend on (exact, see ``successor``).
    chunk_pairs : int
        (cell, input) pairs processed at once; bounds the temporaries.
    memory_limit_bytes : int, optional
        Refuse problems whose estimated footprint exceeds it; default 80 % of
        the memory available now (``memory.memory_limit``).
    inter_sample : bool
        Also empty the pairs whose reach set over [0, tau] could meet the
        avoid set or leave the domain (``between_samples``); needs a
        growth-bound matrix L(u).
    kernel : str
        How the generic path (no invariance table) computes its posts:
        ``"compiled"`` the numba kernel (``kernels.compiled_field``; needs a
        ``CompiledField``, as ``abstract_plant`` gives, and ``inter_sample=False``),
        ``"numpy"`` the vectorized numpy path, ``"auto"`` (default) the kernel where
        it applies and the problem has at least ``AUTO_COMPILED_PAIRS`` (cell,
        input) pairs (below, compiling a new plant's kernel, once per plant and
        machine, costs more than numpy), else numpy. All give the same
        transitions.
    """

    tau: float
    substeps: int = 10
    measurement_error: np.ndarray | None = None
    use_translation_invariance: bool = True
    chunk_pairs: int = 1 << 19
    memory_limit_bytes: int | None = None
    inter_sample: bool = False
    kernel: str = "auto"

    def __post_init__(self):
        object.__setattr__(self, "tau", positive_real(
            self.tau, "AbstractionOptions.tau", fix="give the sampling time in seconds"))
        object.__setattr__(self, "substeps",
                           positive_integer(self.substeps, "AbstractionOptions.substeps"))
        object.__setattr__(self, "chunk_pairs",
                           positive_integer(self.chunk_pairs, "AbstractionOptions.chunk_pairs"))
        if self.memory_limit_bytes is not None:
            object.__setattr__(self, "memory_limit_bytes", positive_integer(
                self.memory_limit_bytes, "AbstractionOptions.memory_limit_bytes",
                fix="give a byte count, or None for 80 % of the available memory"))
        if self.measurement_error is not None:
            z = finite_array(self.measurement_error, "AbstractionOptions.measurement_error")
            if z.ndim != 1 or np.any(z < 0):
                raise ParameterError(f"AbstractionOptions.measurement_error must be (n,) >= 0, "
                                     f"got {z.tolist()}")
            object.__setattr__(self, "measurement_error", z)
        one_of(self.kernel, "AbstractionOptions.kernel", KERNELS)
        for name in ("use_translation_invariance", "inter_sample"):
            if not isinstance(getattr(self, name), bool | np.bool_):
                raise ParameterTypeError(f"AbstractionOptions.{name} must be a bool, got "
                                         f"{getattr(self, name)!r}")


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
    domain_cells : ndarray (D,) of ``grid.index_dtype``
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
    inter_sample : bool
        Whether the avoid set and the domain hold between samples too.
    plant_identity : dict
        ``Plant.identity()`` of the plant it was made for ({} if unknown).
    kernel : str
        How the posts were computed: "compiled", "numpy" or "table" (the invariance
        shortcut); "" when loaded from a file.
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
    inter_sample: bool = False
    plant_identity: dict = field(default_factory=dict)
    kernel: str = ""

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

    def domain_set(self) -> CellSet:
        """The domain as a CellSet (no grid-sized array)."""
        return cell_set(self.grid, self.domain_cells, "Abstraction.domain_cells", True)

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

    def save(self, path: str | Path) -> Path:
        """Write to ``.npz`` with kind, format version and identity (``abstraction_file``)."""
        return write_abstraction_file(path, vars(self))

    @classmethod
    def load(cls, path: str | Path) -> Abstraction:
        """Read and check a file written by ``save`` (FileFormatError naming the field)."""
        return cls(**read_abstraction_file(path))


def compute_abstraction(vector_field: BatchVectorField, grid: UniformGrid, inputs: np.ndarray,
                        growth_bound: GrowthBound, options: AbstractionOptions, *,
                        domain=None, avoid=None, invariant_dims: tuple[int, ...] = (),
                        progress: ProgressCallback | None = None,
                        executor: Executor | None = None) -> Abstraction:
    """Algorithm 4: F2 over the domain cells of ``grid`` for the input alphabet ``inputs``.

    Parameters
    ----------
    vector_field : callable
        f(X (N, n), U (N, m)) -> (N, n), vectorized (``plant.f_batch``), or a
        ``CompiledField`` (f with its compiled kernel).
    grid : UniformGrid
    inputs : ndarray (M, m)
        Finite.
    growth_bound : GrowthBound
    options : AbstractionOptions
    domain : bool mask (num grid cells,) or int flat indices, optional
        X2-bar; default every cell. Posts leaving it give F2 = empty.
    avoid : bool mask (num grid cells,) or int flat indices, optional
        Source cells whose F2 is emptied (reach-avoid, as SCOTS's ``avoid``);
        with ``inter_sample`` also the cells no state may meet between samples.
    invariant_dims : tuple of int
        Dimensions f does not depend on (``successor.invariant_dimensions``).
    executor : concurrent.futures.Executor, optional
        Runs the chunks of cells (``distribute``); None computes in this
        process. The result is the same either way. The translation-invariance
        shortcut always runs in process.

    Raises
    ------
    MemoryLimitError
        Before allocating, if the estimate exceeds ``options.memory_limit_bytes``.
    """
    start = time.perf_counter()
    problem = _Problem.of(vector_field, grid, inputs, growth_bound, options, domain, avoid,
                          invariant_dims, executor)
    problem.refuse_if_too_big()
    work = problem.allocate()
    D = work.domain_cells.size
    cells_per_chunk = max(1, options.chunk_pairs // problem.inputs.shape[0])
    chunks = [np.arange(first, min(first + cells_per_chunk, D))
              for first in range(0, D, cells_per_chunk)]
    if executor is not None and work.table is None:
        fill_on_executor(executor, work, chunks, progress)
    else:
        for local in chunks:
            work.fill(local)
            if progress is not None:
                progress("abstraction", int(local[-1] + 1), D)
    seconds = time.perf_counter() - start
    _log.info("abstraction: %d cells x %d inputs, %d transitions, %.2f s (%s)", D,
              problem.inputs.shape[0], work.stats.transitions, seconds, problem.kernel)
    return Abstraction(grid=grid, inputs=problem.inputs, tau=options.tau,
                       domain_cells=work.domain_cells, avoid_cells=work.avoid_of_domain,
                       post_offset=work.offset, post_extent=work.extent, radii=work.radii,
                       measurement_error=work.z, num_transitions=int(work.stats.transitions),
                       offset_min=work.stats.offset_min, offset_max=work.stats.offset_max,
                       seconds=seconds, inter_sample=options.inter_sample,
                       kernel=problem.kernel)


def planned_kernel(vector_field: BatchVectorField, grid: UniformGrid, inputs: np.ndarray,
                   options: AbstractionOptions, domain=None,
                   invariant_dims: tuple[int, ...] = ()) -> str:
    """The kernel ``compute_abstraction`` would use: "compiled", "numpy" or "table"."""
    growth = GrowthBound(matrix=lambda u, box: np.zeros((grid.dim, grid.dim)))
    return _Problem.of(vector_field, grid, inputs, growth, options, domain, None,
                       invariant_dims).kernel


def check_abstraction_size(vector_field: BatchVectorField, grid: UniformGrid,
                           inputs: np.ndarray, growth_bound: GrowthBound,
                           options: AbstractionOptions, domain=None, avoid=None,
                           invariant_dims: tuple[int, ...] = (),
                           executor: Executor | None = None) -> None:
    """Validate the arguments of ``compute_abstraction`` and refuse what does not fit.

    Allocates nothing proportional to the cells; raises what ``compute_abstraction``
    would raise before its first big allocation (MemoryLimitError, ParameterError, ...).
    """
    _Problem.of(vector_field, grid, inputs, growth_bound, options, domain, avoid,
                invariant_dims, executor).refuse_if_too_big()


@dataclass(frozen=True, eq=False)
class _Problem:
    """The validated arguments of ``compute_abstraction``, before anything big is allocated."""

    f: BatchVectorField
    grid: UniformGrid
    inputs: np.ndarray
    growth: GrowthBound
    options: AbstractionOptions
    domain: CellSet
    avoid: CellSet
    invariant: tuple[int, ...]
    window: tuple[np.ndarray, np.ndarray]
    kernel: str
    distributed: bool

    @classmethod
    def of(cls, f, grid, inputs, growth, options, domain, avoid, invariant_dims,
           executor=None) -> _Problem:
        if not callable(f):
            raise ParameterTypeError(f"compute_abstraction: vector_field must be callable, got "
                                     f"{type(f).__name__}")
        instance_of(grid, "compute_abstraction: grid", UniformGrid)
        instance_of(growth, "compute_abstraction: growth_bound", GrowthBound)
        instance_of(options, "compute_abstraction: options", AbstractionOptions)
        inputs = np.atleast_2d(finite_array(inputs, "compute_abstraction: inputs"))
        if inputs.ndim != 2 or inputs.shape[0] == 0:
            raise DimensionError(f"compute_abstraction: inputs must be (M, m) with M >= 1, got "
                                 f"shape {inputs.shape}")
        invariant = tuple(sorted(set(int(j) for j in invariant_dims)))
        if any(j < 0 or j >= grid.dim for j in invariant):
            raise DimensionError(f"compute_abstraction: invariant_dims {invariant} outside "
                                 f"0..{grid.dim - 1}")
        if options.inter_sample and growth.matrix is None:
            raise ParameterError("compute_abstraction: inter_sample=True needs a growth-bound "
                                 "matrix L(u) (GrowthBound(matrix=...)), not a radius_post")
        domain_set = cell_set(grid, domain, "compute_abstraction: domain", True)
        if domain_set.count == 0:
            raise ParameterError("compute_abstraction: the domain has no cell")
        avoid_set = cell_set(grid, avoid, "compute_abstraction: avoid", False)
        if executor is not None:
            instance_of(executor, "compute_abstraction: executor", Executor)
        uses_table = options.use_translation_invariance and bool(invariant)
        kernel = _kernel(f, options, uses_table, domain_set.count * inputs.shape[0])
        return cls(f, grid, inputs, growth, options, domain_set, avoid_set, invariant,
                   domain_set.window(), kernel, executor is not None and not uses_table)

    @property
    def uses_table(self) -> bool:
        return self.kernel == "table"

    def refuse_if_too_big(self) -> None:
        grid, options = self.grid, self.options
        D, M, n = self.domain.count, self.inputs.shape[0], grid.dim
        counts = self.window[1] - self.window[0] + 1
        classes = 0
        if self.uses_table:
            free = [j for j in range(n) if j not in self.invariant]
            classes = min(D, int(np.prod(counts[free], dtype=float))) if free else 1
        need = abstraction_bytes(
            D, M, n, int(np.prod(counts, dtype=float)),
            index_itemsize=np.dtype(grid.index_dtype).itemsize,
            domain_table=not self.domain.is_all,
            avoid_table=options.inter_sample and self.avoid.count > 0,
            chunk_pairs=options.chunk_pairs, inter_sample=options.inter_sample,
            classes=classes, periodic=grid.periodic, window_counts=counts,
            substeps=options.substeps, in_flight=IN_FLIGHT if self.distributed else 0)
        refuse_if_over(
            need, memory_limit(options.memory_limit_bytes),
            f"compute_abstraction: {D:,} cells x {M} inputs ({D * M:,} pairs, "
            f"{BYTES_PER_PAIR_PER_DIM * n} bytes each, on a window of "
            f"{int(np.prod(counts, dtype=float)):,} cells)",
            "coarsen eta, shrink the domain (a tube) or the inputs, or raise "
            "AbstractionOptions.memory_limit_bytes")

    def allocate(self) -> ChunkWork:
        grid, options = self.grid, self.options
        z = _measurement_error(options, grid)
        radii = self.growth.radii(0.5 * grid.eta + z, self.inputs, options.tau)
        if radii.shape != (self.inputs.shape[0], grid.dim):
            raise DimensionError(f"compute_abstraction: radii have shape {radii.shape}, need "
                                 f"({self.inputs.shape[0]}, {grid.dim})")
        interval = None
        if options.inter_sample:
            interval = self.growth.interval_radii(0.5 * grid.eta + z, self.inputs, options.tau,
                                                  options.substeps)
        domain_cells = self.domain.indices()
        region = DomainRegion(grid, self.domain, self.avoid, *self.window,
                              avoid_boxes=options.inter_sample)
        spread = radii + z
        table = None
        if self.uses_table:
            table = invariant_table(self.f, grid, domain_cells, self.inputs, self.invariant,
                                    spread, options, interval, z)
        D, M, n = domain_cells.size, self.inputs.shape[0], grid.dim
        compiled = self.kernel == "compiled"
        if compiled and not self.distributed:
            self.f.prepare()  # compiles (or loads) the kernel once, before the first chunk
        return ChunkWork(self.f, grid, self.inputs, domain_cells, self.avoid.member(domain_cells),
                         region, table, spread, interval, z, radii, options,
                         np.zeros((D * M, n), dtype=np.int16),
                         np.zeros((D * M, n), dtype=np.uint16), Stats(n), compiled)


def _kernel(f, options: AbstractionOptions, uses_table: bool, pairs: int) -> str:
    """The kernel of the posts: "table", "compiled" or "numpy" (``AbstractionOptions.kernel``)."""
    if options.kernel == "compiled":
        if not isinstance(f, CompiledField):
            raise ParameterError("AbstractionOptions(kernel='compiled') needs the vector field "
                                 "as a CompiledField (abstract_plant builds one from the "
                                 "plant); give kernel='numpy' or 'auto' for a bare callable")
        if options.inter_sample:
            raise ParameterError("AbstractionOptions(kernel='compiled') does not check between "
                                 "samples yet; give kernel='auto' (numpy with inter_sample) or "
                                 "inter_sample=False")
    if uses_table:
        return "table"
    if options.kernel == "numpy" or not isinstance(f, CompiledField) or options.inter_sample:
        return "numpy"
    if options.kernel == "auto" and pairs < AUTO_COMPILED_PAIRS:
        return "numpy"
    return "compiled"


def _measurement_error(options: AbstractionOptions, grid: UniformGrid) -> np.ndarray:
    if options.measurement_error is None:
        return grid.eta / 1e10
    z = options.measurement_error.reshape(-1)
    if z.shape != (grid.dim,):
        raise DimensionError(f"AbstractionOptions.measurement_error has shape {z.shape}; the "
                             f"grid has dimension {grid.dim}")
    return z
