"""Uniform grids of cells: the state alphabet X2 and the input alphabet U2 (paper eq. 4.1.9-4.1.10).

Convention (SCOTS v0.2, ``UniformGrid.hh``): in a non-periodic dimension the
grid points are the multiples of eta inside the bounds, ``k * eta`` for
``ceil(lb / eta) <= k <= floor(ub / eta)``; each grid point c is the centre of
the cell ``c + [-eta/2, eta/2]`` (eq. 4.1.10). Cells are numbered in
lexicographic order with dimension 0 fastest (SCOTS's ``m_NN``): the flat index
of the multi-index ``i`` is ``sum_j i_j * stride_j``.

A *periodic* dimension (an angle; SCOTS has none) instead tiles [lb, ub)
exactly: ``(ub - lb) / eta`` must be an integer count, the centres are
``lb + (k + 1/2) eta`` and indices wrap around modulo the count.

A point outside every cell maps to the overflow symbol, index ``-1``.

Counts. ``from_box`` takes cell widths, and the cell count per dimension is
whatever the aligned multiples of eta in the bounds give: not
``(ub - lb) / eta`` and not ``(ub - lb) / eta + 1`` in general, and it changes
with where the bounds lie relative to the multiples (eta = width / 19 gives 20
points only if lb is itself a multiple of eta, else 19). Read ``grid.counts``
(and ``origin``, ``covered_box``) for what was built. ``from_counts`` takes the
counts instead and builds exactly those: the cells tile the box, centres
``lb + (k + 1/2) eta`` with ``eta = (ub - lb) / count`` (the periodic
convention, used in every dimension).

Index dtypes (chosen once per grid, from its size, at construction):

- flat cell indices are *stored* as ``index_dtype`` (int32 while the grid has
  at most 2^31 - 1 cells, else int64) and always *computed* in int64
  (``multi @ strides``, summed-area table offsets, ``extent * stride``);
- multi-indices are stored as ``multi_index_dtype`` (int32 while every count
  plus the largest post offset fits, else int64);
- a grid of more than ``MAX_CELLS`` = 2^62 cells cannot be indexed in int64
  with room for that arithmetic and is refused with a ParameterError.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from systems.box import Box
from systems.errors import DimensionError, ParameterError
from systems.validation import finite_array, instance_of, positive_integer

OVERFLOW = -1
"""The overflow symbol: the flat index of a point outside the grid."""

GRID_ROUNDING = 1e-9
"""Relative slack of the bound-to-index rounding (SCOTS uses eta / 1e10 in ``UniformGrid``)."""

MAX_CELLS = 2**62
"""The largest grid: flat indices, and sums of a flat index and a few strides, stay in int64."""

INT32_CELLS = 2**31 - 1
"""Grids up to this many cells store flat indices as int32."""

MULTI_INDEX_HEADROOM = 2**16
"""Room above every count for a multi-index plus a post offset (int16) in int32."""
@dataclass(frozen=True)
class UniformGrid:
    """A uniform grid of ``prod(counts)`` cells of size ``eta``.

    Attributes
    ----------
    origin : ndarray (n,)
        Centre of cell (0, ..., 0).
    eta : ndarray (n,)
        Cell widths (grid point distances), > 0.
    counts : ndarray of int64 (n,)
        Cells per dimension.
    periodic : tuple of bool
        Which dimensions wrap around.
    """

    origin: np.ndarray
    eta: np.ndarray
    counts: np.ndarray
    periodic: tuple[bool, ...]

    def __post_init__(self):
        origin = finite_array(self.origin, "UniformGrid.origin").reshape(-1)
        eta = finite_array(self.eta, "UniformGrid.eta").reshape(-1)
        raw = np.asarray(self.counts).reshape(-1)
        if raw.dtype.kind not in "iu" and not (raw.dtype.kind == "f" and np.all(
                np.isfinite(raw)) and np.all(raw == np.round(raw))):
            raise ParameterError(f"UniformGrid.counts must be integers, got {raw.tolist()}")
        counts = raw.astype(np.int64)
        periodic = tuple(bool(p) for p in self.periodic)
        if not (origin.shape == eta.shape == counts.shape) or len(periodic) != origin.size:
            raise DimensionError(
                f"UniformGrid: origin {origin.shape}, eta {eta.shape}, counts {counts.shape} and "
                f"periodic ({len(periodic)}) must all have length n"
            )
        if origin.size == 0:
            raise DimensionError("UniformGrid: a grid needs at least one dimension")
        if np.any(~(eta > 0)):
            raise ParameterError(f"UniformGrid: eta must be > 0 in every dimension, got {eta}")
        if np.any(counts < 1):
            raise ParameterError(f"UniformGrid: every dimension needs >= 1 cell, got {counts}")
        cells = 1
        for c in counts.tolist():  # Python ints: no overflow on the way
            cells *= int(c)
        if cells > MAX_CELLS:
            raise ParameterError(
                f"UniformGrid: counts {counts.tolist()} make {cells:.3e} cells, more than "
                f"{MAX_CELLS:.3e} (2^62), which int64 flat indices cannot address; use a coarser "
                "eta or a smaller box"
            )
        for name, value in (("origin", origin), ("eta", eta), ("counts", counts)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "periodic", periodic)
        object.__setattr__(self, "_num_cells", cells)

    # -- construction -------------------------------------------------------------

    @classmethod
    def from_box(cls, box: Box, eta, periodic=None) -> UniformGrid:
        """The grid of eq. (4.1.10) over ``box`` with cell widths ``eta`` (SCOTS alignment).

        The grid points are the integer multiples of eta inside the bounds, so
        the cell count per dimension (``counts`` of the result) follows from
        that alignment, not from ``(ub - lb) / eta``, and the cells need not
        start at ``lb`` (see the module docstring); read ``counts``, or build
        with ``from_counts`` when the counts matter.

        Raises ParameterError for eta <= 0, an unbounded box, a box holding no
        grid point, or a periodic dimension whose width is not a multiple of eta.
        """
        instance_of(box, "UniformGrid.from_box: box", Box)
        eta = np.atleast_1d(finite_array(eta, "UniformGrid.from_box: eta"))
        if eta.shape != (box.dim,):
            raise DimensionError(f"UniformGrid.from_box: eta has shape {eta.shape}, box has "
                                 f"dimension {box.dim}")
        if np.any(~(eta > 0)):
            raise ParameterError(f"UniformGrid.from_box: eta must be > 0, got {eta.tolist()}")
        if not box.is_bounded:
            raise ParameterError(f"UniformGrid.from_box: the box {box} must be bounded (finite "
                                 "bounds in every dimension)")
        periodic = (False,) * box.dim if periodic is None else tuple(bool(p) for p in periodic)
        if len(periodic) != box.dim:
            raise DimensionError(f"UniformGrid.from_box: periodic has {len(periodic)} entries, "
                                 f"box has dimension {box.dim}")
        origin = np.empty(box.dim)
        counts = np.empty(box.dim, dtype=np.int64)
        for j in range(box.dim):
            lo, hi, e = box.lower[j], box.upper[j], eta[j]
            if periodic[j]:
                cells = (hi - lo) / e
                if abs(cells - round(cells)) > GRID_ROUNDING * max(1.0, cells) or round(cells) < 1:
                    raise ParameterError(
                        f"UniformGrid.from_box: periodic dimension {j} has width {hi - lo}, not a "
                        f"multiple of eta[{j}] = {e}; choose eta = width / integer"
                    )
                if round(cells) > MAX_CELLS:
                    raise ParameterError(f"UniformGrid.from_box: periodic dimension {j} would have "
                                         f"{cells:.3e} cells; use a coarser eta[{j}]")
                origin[j], counts[j] = lo + 0.5 * e, round(cells)
                continue
            k_lo = int(np.ceil(lo / e - GRID_ROUNDING))
            k_hi = int(np.floor(hi / e + GRID_ROUNDING))
            if k_hi < k_lo:
                raise ParameterError(
                    f"UniformGrid.from_box: [{lo}, {hi}] holds no multiple of eta[{j}] = {e}; "
                    "widen the bounds or refine eta"
                )
            if k_hi - k_lo + 1 > MAX_CELLS:
                raise ParameterError(
                    f"UniformGrid.from_box: dimension {j} alone would have {k_hi - k_lo + 1:.3e} "
                    f"cells, more than 2^62; use a coarser eta[{j}] than {e}")
            origin[j], counts[j] = k_lo * e, k_hi - k_lo + 1
        return cls(origin, eta, counts, periodic)

    @classmethod
    def from_counts(cls, box: Box, counts, periodic=None) -> UniformGrid:
        """Exactly ``counts[j]`` cells in dimension j, tiling ``box``: eta = width / count.

        Cell k of dimension j is ``lb_j + [k, k + 1) eta_j`` (centre
        ``lb_j + (k + 1/2) eta_j``), so ``covered_box`` is ``box`` (to rounding:
        a point exactly on a bound may fall on either side, as for every cell
        edge).
        ``periodic`` marks dimensions that wrap around (widths need no
        rounding: eta is the width divided by the count).

        Raises ParameterTypeError for a count that is not an integer,
        ParameterError for a count < 1, an unbounded box or a dimension of zero
        width, DimensionError for counts or periodic of the wrong length.
        """
        instance_of(box, "UniformGrid.from_counts: box", Box)
        raw = np.atleast_1d(np.asarray(counts, dtype=object))
        if raw.shape != (box.dim,):
            raise DimensionError(f"UniformGrid.from_counts: counts has shape {raw.shape}, box "
                                 f"has dimension {box.dim}; give one count per dimension")
        number = np.array([positive_integer(c, f"UniformGrid.from_counts: counts[{j}]",
                                            fix="give a whole number of cells >= 1")
                           for j, c in enumerate(raw.tolist())], dtype=np.int64)
        if not box.is_bounded:
            raise ParameterError(f"UniformGrid.from_counts: the box {box} must be bounded (finite "
                                 "bounds in every dimension)")
        width = box.upper - box.lower
        if np.any(~(width > 0)):
            raise ParameterError(f"UniformGrid.from_counts: the box {box} has zero width in "
                                 f"dimensions {np.flatnonzero(~(width > 0)).tolist()}; cells "
                                 "need a width > 0 (widen the bounds)")
        periodic = (False,) * box.dim if periodic is None else tuple(bool(p) for p in periodic)
        if len(periodic) != box.dim:
            raise DimensionError(f"UniformGrid.from_counts: periodic has {len(periodic)} "
                                 f"entries, box has dimension {box.dim}")
        eta = width / number
        return cls(box.lower + 0.5 * eta, eta, number, periodic)

    # -- sizes ----------------------------------------------------------------------

    @property
    def dim(self) -> int:
        return int(self.eta.size)

    @property
    def num_cells(self) -> int:
        return self._num_cells

    @property
    def index_dtype(self) -> type:
        """Storage dtype of flat cell indices: int32 up to 2^31 - 1 cells, else int64."""
        return np.int32 if self._num_cells <= INT32_CELLS else np.int64

    @property
    def multi_index_dtype(self) -> type:
        """Storage dtype of multi-indices: int32 while counts + 2^16 fit, else int64."""
        return np.int32 if int(self.counts.max()) + MULTI_INDEX_HEADROOM <= INT32_CELLS \
            else np.int64

    @property
    def strides(self) -> np.ndarray:
        """Flat-index strides (int64), dimension 0 fastest (SCOTS's NN)."""
        return np.concatenate([[1], np.cumprod(self.counts[:-1])]).astype(np.int64)

    @property
    def shape(self) -> tuple[int, ...]:
        """Shape of a C-ordered array indexed [i_{n-1}, ..., i_0] that matches flat indices."""
        return tuple(int(c) for c in self.counts[::-1])

    @property
    def last(self) -> np.ndarray:
        """Centre of the last cell in each dimension."""
        return self.origin + (self.counts - 1) * self.eta

    @property
    def covered_box(self) -> Box:
        """The union of all cells: [origin - eta/2, last + eta/2]."""
        return Box(self.origin - 0.5 * self.eta, self.last + 0.5 * self.eta)

    # -- index <-> point --------------------------------------------------------------

    def multi_to_flat(self, multi) -> np.ndarray:
        """Flat indices of multi-indices (N, n) (periodic dimensions wrapped)."""
        k = np.asarray(multi, dtype=np.int64)
        k = self._wrap(k)
        return k @ self.strides

    def flat_to_multi(self, flat) -> np.ndarray:
        """Multi-indices (N, n) of flat indices (N,)."""
        f = np.asarray(flat, dtype=np.int64).reshape(-1)
        return (f[:, None] // self.strides[None, :]) % self.counts[None, :]

    def centers(self, flat=None) -> np.ndarray:
        """Cell centres (N, n) of flat indices (all cells when omitted), as SCOTS's ``itox``."""
        if flat is None:
            flat = np.arange(self.num_cells)
        return self.origin + self.flat_to_multi(flat) * self.eta

    def point_to_multi(self, points) -> tuple[np.ndarray, np.ndarray]:
        """(multi-indices (N, n), inside (N,)) of points (N, n); outside rows are garbage."""
        p = np.asarray(points, dtype=float)
        if p.ndim == 1:
            p = p[None, :]
        if p.shape[-1] != self.dim:
            raise DimensionError(f"UniformGrid: points have {p.shape[-1]} components, grid has "
                                 f"{self.dim}")
        finite = np.all(np.isfinite(p), axis=1)
        scaled = np.floor((np.where(finite[:, None], p, 0.0) - self.origin + 0.5 * self.eta)
                          / self.eta)
        k = np.clip(scaled, -1, self.counts).astype(np.int64)  # clip: no overflow in the cast
        periodic = np.array(self.periodic)
        if periodic.any():
            # The remainder in floating point (exact on whole numbers), then the cast: a huge
            # angle wraps to its true cell instead of overflowing the int64 cast.
            k[:, periodic] = np.mod(scaled[:, periodic], self.counts[periodic]).astype(np.int64)
        inside = np.all((k >= 0) & (k < self.counts), axis=1) & finite
        return k, inside

    def point_to_flat(self, points) -> np.ndarray:
        """Flat cell index of each point (N, n); the overflow symbol -1 outside (SCOTS ``xtoi``)."""
        k, inside = self.point_to_multi(points)
        flat = np.where(inside, np.clip(k, 0, self.counts - 1) @ self.strides, OVERFLOW)
        return flat.astype(np.int64)

    def wrap_points(self, points) -> np.ndarray:
        """Points (N, n) with each periodic coordinate taken into the grid's period
        [origin - eta/2, origin - eta/2 + count eta); other coordinates unchanged."""
        p = np.array(points, dtype=float, ndmin=2)
        periodic = np.array(self.periodic)
        if periodic.any():
            low = (self.origin - 0.5 * self.eta)[periodic]
            period = (self.counts * self.eta)[periodic]
            p[:, periodic] = low + np.mod(p[:, periodic] - low, period)
        return p

    def _wrap(self, k: np.ndarray) -> np.ndarray:
        if any(self.periodic):
            k = k.copy()
            periodic = np.array(self.periodic)
            k[..., periodic] %= self.counts[periodic]
        return k

    # -- sets of cells ----------------------------------------------------------------

    def cells_inside(self, box: Box) -> np.ndarray:
        """Mask (num_cells,) of the cells contained in ``box`` (eq. 4.1.11, goal sets)."""
        return self._box_mask(box, inner=True)

    def cells_meeting(self, box: Box) -> np.ndarray:
        """Mask (num_cells,) of the cells meeting ``box`` (eq. 4.1.12: initial, avoid sets)."""
        return self._box_mask(box, inner=False)

    def _box_mask(self, box: Box, inner: bool) -> np.ndarray:
        if box.dim != self.dim:
            raise DimensionError(f"UniformGrid: box has dimension {box.dim}, grid has {self.dim}")
        axes = []
        for j in range(self.dim):
            c = self.origin[j] + np.arange(self.counts[j]) * self.eta[j]
            h = 0.5 * self.eta[j]
            if inner:
                axes.append((c - h >= box.lower[j]) & (c + h <= box.upper[j]))
            else:
                axes.append((c + h >= box.lower[j]) & (c - h <= box.upper[j]))
        mask = axes[0]
        for a in axes[1:]:
            mask = (a[:, None] & mask[None, :]).reshape(-1)  # dimension 0 fastest
        return mask

    def crop(self, lower_index, upper_index) -> UniformGrid:
        """The sub-grid of multi-indices ``lower_index..upper_index`` (inclusive).

        The restriction used by the tube: the same cells, renumbered. A periodic
        dimension can only be kept whole.
        """
        lo = np.asarray(lower_index, dtype=np.int64)
        hi = np.asarray(upper_index, dtype=np.int64)
        if lo.shape != (self.dim,) or hi.shape != (self.dim,):
            raise DimensionError(f"UniformGrid.crop: index bounds must have shape ({self.dim},)")
        if np.any(lo < 0) or np.any(hi >= self.counts) or np.any(lo > hi):
            raise ParameterError(f"UniformGrid.crop: need 0 <= {lo} <= {hi} < {self.counts}")
        for j, p in enumerate(self.periodic):
            if p and (lo[j] != 0 or hi[j] != self.counts[j] - 1):
                raise ParameterError(f"UniformGrid.crop: periodic dimension {j} must be kept whole")
        return UniformGrid(self.origin + lo * self.eta, self.eta, hi - lo + 1, self.periodic)

    def as_arrays(self, prefix: str) -> dict[str, np.ndarray]:
        """Plain arrays for ``.npz`` storage."""
        return {f"{prefix}_origin": self.origin, f"{prefix}_eta": self.eta,
                f"{prefix}_counts": self.counts, f"{prefix}_periodic": np.array(self.periodic)}

    @classmethod
    def from_arrays(cls, data, prefix: str) -> UniformGrid:
        return cls(data[f"{prefix}_origin"], data[f"{prefix}_eta"], data[f"{prefix}_counts"],
                   tuple(bool(p) for p in data[f"{prefix}_periodic"]))

    def __eq__(self, other) -> bool:
        return (isinstance(other, UniformGrid) and self.periodic == other.periodic
                and np.array_equal(self.origin, other.origin)
                and np.array_equal(self.eta, other.eta)
                and np.array_equal(self.counts, other.counts))

    def __hash__(self) -> int:
        return hash((self.origin.tobytes(), self.eta.tobytes(), self.counts.tobytes(),
                     self.periodic))
