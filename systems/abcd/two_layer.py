r"""Two-layer synthesis: a coarse grid everywhere, then a nested fine grid only where needed.

Layer 1 solves reach(-avoid) on a coarse grid X_c (cell widths eta_c) over its whole
domain: winning set W_c with values V_c. Layer 2 refines every cell by k_i per dimension,

.. math::
    \eta_f = \eta_c / k, \qquad o_f = o_c - \eta_c / 2 + \eta_f / 2,

so each coarse cell is exactly the union of prod(k) fine cells (:func:`refine_grid`),
and solves reach-avoid on the fine grid restricted to the *region where it is needed*:

.. math::
    D_f = \mathrm{fine}(W_c \oplus B_b) \cup R, \qquad
    G_f = \mathrm{fine}(W_c) \cup \mathrm{target}_f,

the fine cells of the coarse winning set dilated by ``band`` coarse cells in every
dimension (the frontier) and of an optional user region R (e.g. a lane or a tube around
a planned path), with the coarse winning set as part of the fine goal. Posts that leave
D_f are unusable (as any post leaving a domain), so the fine layer never computes the
interior of W_c beyond its cells' own transitions, nor anything far from the frontier
or outside R.

Why the fine cells of W_c may be taken as won. With the same tau, inputs, growth bound
matrix L (same growth box) and measurement error on both layers, a fine cell c_f inside
a coarse cell c_c has centre x_f with |x_f - x_c| <= r_c - r_f (r = eta / 2), so the
growth bound (eq. 4.1.15) gives

.. math::
    |\varphi(\tau, x_f, u) - \varphi(\tau, x_c, u)| \le e^{L\tau} (r_c - r_f)
    \;\Rightarrow\; \varphi(\tau, x_f, u) + [-r'_f, r'_f] \subseteq
    \varphi(\tau, x_c, u) + [-r'_c, r'_c],

the fine post lies in the coarse post; the cells it meets lie in coarse cells the coarse
post meets. By induction on V_c, every fine cell of W_c wins the fine game with the
coarse cell's input in at most V_c steps. ``tests/abcd/test_two_layer.py`` checks the
consequence on a small case: the two-layer winning set never holds a cell the single
fine-grid synthesis loses.

The controller (:attr:`TwoLayerResult.controller`) is one lookup table on the fine grid:
fine cells of W_c carry their coarse cell's input and value V_c; the fine layer's other
winning cells carry its input and the value V_f + max V_c (V_f >= 1 counts steps to
G_f), so the value still drops along every transition and ``verify_controller`` checks
the whole controller against the fine abstraction.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from systems.abcd.abstraction import Abstraction
from systems.abcd.controller import Controller
from systems.abcd.grid import UniformGrid
from systems.abcd.plant_abstraction import PlantAbstractionOptions, abstract_plant
from systems.abcd.synthesis import SynthesisOptions, SynthesisResult, solve_reach
from systems.errors import DimensionError, ParameterError, ParameterTypeError
from systems.plants.plant import Plant
from systems.progress import ProgressCallback
from systems.validation import instance_of, integer

CellsOf = Callable[[UniformGrid], np.ndarray]
"""A set of cells given by a rule that works on any grid: grid -> bool mask (num_cells,)."""


def refine_grid(grid: UniformGrid, refinement) -> UniformGrid:
    """The grid whose cells split each cell of ``grid`` into ``refinement[i]`` equal parts.

    Parameters
    ----------
    grid : UniformGrid
    refinement : sequence of int (n,)
        k_i >= 1 per dimension (1 keeps the dimension).
    """
    instance_of(grid, "refine_grid: grid", UniformGrid)
    k = _refinement(refinement, grid.dim)
    eta = grid.eta / k
    return UniformGrid(grid.origin - 0.5 * grid.eta + 0.5 * eta, eta, grid.counts * k,
                       grid.periodic)


def fine_mask(coarse: UniformGrid, mask: np.ndarray, refinement) -> np.ndarray:
    """The fine cells (bool, fine grid's num_cells) inside the coarse cells of ``mask``."""
    k = _refinement(refinement, coarse.dim)
    out = np.asarray(mask, dtype=bool).reshape(coarse.shape)
    for axis, factor in enumerate(k[::-1]):  # grid.shape is [i_{n-1}, ..., i_0]
        out = np.repeat(out, int(factor), axis=axis)
    return out.reshape(-1)


def dilate_cells(grid: UniformGrid, mask: np.ndarray, band: int) -> np.ndarray:
    """Cells within ``band`` cells of ``mask`` in every dimension (a box dilation, L-inf)."""
    out = np.asarray(mask, dtype=bool).reshape(grid.shape).copy()
    for axis in range(grid.dim):
        base = out.copy()
        size = base.shape[axis]
        for shift in range(1, min(band, size - 1) + 1):
            lead = [slice(None)] * grid.dim
            lag = [slice(None)] * grid.dim
            lead[axis], lag[axis] = slice(shift, None), slice(None, size - shift)
            out[tuple(lead)] |= base[tuple(lag)]
            out[tuple(lag)] |= base[tuple(lead)]
    return out.reshape(-1)


@dataclass(frozen=True, eq=False)
class TwoLayerProblem:
    """A reach(-avoid) problem stated once for both layers.

    Attributes
    ----------
    plant : Plant
    coarse_grid : UniformGrid
        Layer 1's grid (its domain: every cell).
    refinement : ndarray of int (n,)
        k_i: fine cells per coarse cell in dimension i.
    input_grid : UniformGrid
    options : PlantAbstractionOptions
        Shared by both layers. Give ``growth_box`` so that both use the same L (module
        docstring); without it each layer derives L on its own domain's box.
    target : callable grid -> bool mask
        The goal cells on any grid (e.g. ``lambda g: g.cells_inside(box)``).
    avoid : callable grid -> bool mask, optional
    region : callable grid -> bool mask, optional
        Fine cells always in layer 2's domain (a lane, a tube), beside the frontier band.
    band : int
        Coarse cells around W_c whose fine cells layer 2 solves (>= 0).
    """

    plant: Plant
    coarse_grid: UniformGrid
    refinement: np.ndarray
    input_grid: UniformGrid
    options: PlantAbstractionOptions
    target: CellsOf
    avoid: CellsOf | None = None
    region: CellsOf | None = None
    band: int = 2

    def __post_init__(self):
        instance_of(self.plant, "TwoLayerProblem.plant", Plant)
        instance_of(self.coarse_grid, "TwoLayerProblem.coarse_grid", UniformGrid)
        instance_of(self.input_grid, "TwoLayerProblem.input_grid", UniformGrid)
        instance_of(self.options, "TwoLayerProblem.options", PlantAbstractionOptions)
        object.__setattr__(self, "refinement",
                           _refinement(self.refinement, self.coarse_grid.dim))
        object.__setattr__(self, "band", integer(self.band, "TwoLayerProblem.band", lower=0))
        for name in ("target", "avoid", "region"):
            rule = getattr(self, name)
            if (rule is not None or name == "target") and not callable(rule):
                raise ParameterTypeError(f"TwoLayerProblem.{name} must be a callable grid -> "
                                         "bool mask (e.g. lambda g: g.cells_inside(box))")

    @property
    def fine_grid(self) -> UniformGrid:
        return refine_grid(self.coarse_grid, self.refinement)

    def cells(self, name: str, grid: UniformGrid) -> np.ndarray | None:
        """The rule ``name`` evaluated on ``grid``: a bool mask (None if no rule)."""
        rule = getattr(self, name)
        if rule is None:
            return None
        mask = np.asarray(rule(grid))
        if mask.dtype != bool or mask.shape != (grid.num_cells,):
            raise DimensionError(f"TwoLayerProblem.{name} gave {mask.dtype} {mask.shape}; it "
                                 f"must return one bool per grid cell ({grid.num_cells})")
        return mask


@dataclass(frozen=True, eq=False)
class TwoLayerResult:
    """Both layers and the combined controller (module docstring).

    Attributes
    ----------
    controller : Controller
        On the fine grid: fine cells of W_c and the fine layer's winners.
    coarse_abstraction, fine_abstraction : Abstraction
    coarse_result, fine_result : SynthesisResult
    coarse_seconds, fine_seconds : float
        Abstraction + synthesis of each layer.
    """

    controller: Controller
    coarse_abstraction: Abstraction
    coarse_result: SynthesisResult
    fine_abstraction: Abstraction
    fine_result: SynthesisResult
    coarse_seconds: float
    fine_seconds: float

    @property
    def fine_domain_fraction(self) -> float:
        """Layer 2's domain cells over the fine grid's cells."""
        return self.fine_abstraction.num_cells / self.fine_abstraction.grid.num_cells


def solve_two_layer(problem: TwoLayerProblem, synthesis: SynthesisOptions | None = None,
                    progress: ProgressCallback | None = None,
                    executor=None) -> TwoLayerResult:
    """Coarse reach-avoid everywhere, then fine reach-avoid on the frontier band and region.

    Raises
    ------
    ParameterError
        The target holds no coarse cell and no fine cell of the region (nothing to grow from).
    """
    instance_of(problem, "solve_two_layer: problem", TwoLayerProblem)
    start = time.perf_counter()
    coarse, plant, fine = problem.coarse_grid, problem.plant, problem.fine_grid
    region, avoid_f = problem.cells("region", fine), problem.cells("avoid", fine)
    avoid_c = problem.cells("avoid", coarse)
    coarse_abs = abstract_plant(plant, coarse, problem.input_grid, problem.options,
                                avoid=avoid_c, progress=progress, executor=executor)
    target_c = problem.cells("target", coarse)
    if target_c is not None and (target_c & ~_or_none(avoid_c, coarse)).any():
        coarse_res = solve_reach(coarse_abs, target_c, avoid=avoid_c, options=synthesis,
                                 progress=progress)
    else:
        coarse_res = None
    coarse_s = time.perf_counter() - start
    start = time.perf_counter()
    won_c = np.zeros(coarse.num_cells, dtype=bool)
    if coarse_res is not None:
        won_c[coarse_abs.domain_cells[coarse_res.winning]] = True
    domain_f = fine_mask(coarse, dilate_cells(coarse, won_c, problem.band), problem.refinement)
    if region is not None:
        domain_f |= region
    won_f = fine_mask(coarse, won_c, problem.refinement)
    goal_f = (problem.cells("target", fine) | won_f) & domain_f & ~_or_none(avoid_f, fine)
    if not goal_f.any():
        raise ParameterError("solve_two_layer: neither layer has a goal cell (the coarse layer "
                             "wins nothing and the target misses the fine region); enlarge the "
                             "target or the region")
    fine_abs = abstract_plant(plant, fine, problem.input_grid, problem.options,
                              domain=domain_f, avoid=avoid_f, progress=progress,
                              executor=executor)
    fine_res = solve_reach(fine_abs, goal_f, avoid=avoid_f, options=synthesis,
                           progress=progress)
    controller = _combined_controller(problem, coarse_abs, coarse_res, fine_abs, fine_res,
                                      won_f)
    return TwoLayerResult(controller, coarse_abs, coarse_res if coarse_res is not None else
                          _empty_result(coarse_abs), fine_abs, fine_res, coarse_s,
                          time.perf_counter() - start)


def _combined_controller(problem, coarse_abs, coarse_res, fine_abs, fine_res,
                         won_f) -> Controller:
    """One table on the fine grid: W_c's fine cells from layer 1, the rest from layer 2."""
    cells = fine_abs.domain_cells[fine_res.winning].astype(np.int64)
    value = fine_res.value[fine_res.winning].astype(np.int64)
    choice = fine_res.input_index[fine_res.winning].astype(np.int32)
    from_coarse = won_f[cells]
    if coarse_res is not None and from_coarse.any():
        parent = _parent_flat(problem, cells[from_coarse])
        local = np.searchsorted(coarse_abs.domain_cells, parent)
        value[from_coarse] = coarse_res.value[local]
        choice[from_coarse] = coarse_res.input_index[local]
        top = int(coarse_res.value[coarse_res.winning].max())
        lifted = ~from_coarse & (value > 0)
        value[lifted] += top
    M = fine_abs.inputs.shape[0]
    allowed = np.zeros((cells.size, M), dtype=bool)
    chosen = np.flatnonzero(choice >= 0)
    allowed[chosen, choice[chosen]] = True
    inputs = fine_abs.inputs
    spec = "reach" if problem.avoid is None else "reach_avoid"
    return Controller(spec, fine_abs.grid, inputs.copy(), fine_abs.tau, cells,
                      value.astype(np.int32), choice, allowed,
                      inputs[np.argmin(np.linalg.norm(inputs, axis=1))],
                      fine_abs.inter_sample, dict(fine_abs.plant_identity))


def _parent_flat(problem: TwoLayerProblem, fine_cells: np.ndarray) -> np.ndarray:
    """Flat coarse index of each fine cell's coarse cell."""
    multi = problem.fine_grid.flat_to_multi(fine_cells) // problem.refinement
    return problem.coarse_grid.multi_to_flat(multi)


def _or_none(mask, grid: UniformGrid) -> np.ndarray:
    return np.zeros(grid.num_cells, dtype=bool) if mask is None else mask


def _empty_result(abstraction: Abstraction) -> SynthesisResult:
    D = abstraction.num_cells
    return SynthesisResult("reach_avoid", np.zeros(D, dtype=bool), np.full(D, -1, np.int32),
                           np.full(D, -1, np.int32), None, 0, 0.0)


def _refinement(refinement, n: int) -> np.ndarray:
    k = np.atleast_1d(np.asarray(refinement))
    if k.shape != (n,):
        raise DimensionError(f"two-layer refinement has shape {k.shape}; give one integer "
                             f"k_i >= 1 per dimension ({n})")
    return np.array([integer(v, f"refinement[{i}]", lower=1) for i, v in enumerate(k.tolist())],
                    dtype=np.int64)
