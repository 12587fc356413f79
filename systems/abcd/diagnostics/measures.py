"""What ``diagnosis`` measures: posts per dimension, tube connectivity, the initial state's cell.

Everything is read from the stored abstraction (post boxes as lower offset and
extent per (cell, input) pair, the growth-bound radii r'), the synthesis result,
and the tube's nodes; nothing is re-integrated.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from systems.abcd.abstraction import Abstraction
from systems.abcd.synthesis import SynthesisResult
from systems.abcd.tube import Tube
from systems.trajopt.reference import Reference
from systems.validation import instance_of

MEDIAN_SAMPLE = 200_000
"""Usable pairs (evenly strided) over which the medians of the post statistics are taken."""

REFERENCE_POINTS_PER_NODE = 20
"""Dense samples of the reference per node interval for the 'reference leaves the tube' check."""


@dataclass(frozen=True)
class PostStatistics:
    """Posts of the pairs of ``over`` ("losing cells" if any lose, else "all cells").

    Per dimension: ``inflation`` = max over inputs of r'_i / (eta_i / 2 + z_i),
    the growth-bound inflation per step; ``bound_cells`` = min over inputs of
    2 (r'_i + z_i) / eta_i + 1, the cells the narrowest post spans by its growth
    bound (whether or not it stays in the domain); ``post_cells`` the median
    cells a usable post spans; ``displacement_cells`` the median |centre of the post -
    source cell| in cells. ``usable_fraction``: pairs with F2 non-empty;
    ``self_loop_fraction``: usable pairs whose post holds the source cell;
    ``stuck_cells``: cells of ``over`` outside the goal whose usable posts all
    hold their own cell; ``no_input_cells``: those with no usable pair.
    """

    over: str
    cells: int
    inflation: np.ndarray
    bound_cells: np.ndarray
    post_cells: np.ndarray
    displacement_cells: np.ndarray
    usable_fraction: float
    self_loop_fraction: float
    stuck_cells: int
    no_input_cells: int

    @property
    def stuck_fraction(self) -> float:
        return self.stuck_cells / self.cells if self.cells else 0.0


@dataclass(frozen=True)
class TubeConnectivity:
    """Whether consecutive node boxes x_ref(t_k) +- delta overlap (eq. 4.2.1).

    ``gap_ratio`` is max over k and i of |x_{k+1,i} - x_{k,i}| / (2 delta_i): above
    1 the boxes k and k+1 do not meet. ``connected_spacing`` = node_spacing /
    gap_ratio, the spacing at which the widest step would just close (assuming
    the steps scale with the spacing). ``reference_outside`` is the fraction of
    dense samples of x_ref(t) outside the tube's cells (NaN without a reference).
    ``motion_cells`` is the median over node steps of |x_{k+1,i} - x_{k,i}| / eta_i
    scaled to one sampling time tau: how many cells per step the closed loop
    must advance along the reference.
    """

    node_spacing: float
    gap_ratio: float
    gaps: int
    steps: int
    worst_dimension: int
    connected_spacing: float
    reference_outside: float
    motion_cells: np.ndarray

    @property
    def connected(self) -> bool:
        return self.gaps == 0


@dataclass(frozen=True)
class InitialStateReport:
    """Why x0 wins or loses: its cell's inputs classified by what their posts do."""

    state: np.ndarray
    in_domain: bool
    wins: bool
    value: int
    inputs_leaving: int = 0
    inputs_self_loop: int = 0
    inputs_meeting_losing: int = 0
    nearest_winning_cells: int = -1


def post_statistics(abstraction: Abstraction, result: SynthesisResult,
                    chunk_pairs: int = 1 << 20) -> PostStatistics:
    """The statistics of :class:`PostStatistics`, chunked over the pairs.

    A post holds its source cell when, in every dimension,
    ``offset <= 0 <= offset + extent - 1`` (offsets relative to the source).
    """
    a, M, n = abstraction, abstraction.num_inputs, abstraction.grid.dim
    losing = ~result.winning
    cells = np.flatnonzero(losing) if losing.any() else np.arange(a.num_cells)
    goal = result.winning & (result.value == 0)
    stride = max(1, cells.size * M // MEDIAN_SAMPLE)  # at most about MEDIAN_SAMPLE samples
    usable = loops = total = stuck = no_input = 0
    sampled_extent, sampled_shift = [], []
    per_chunk = max(1, chunk_pairs // M)
    for first in range(0, cells.size, per_chunk):
        chunk = cells[first:first + per_chunk]
        rows = (chunk[:, None] * M + np.arange(M)[None, :]).reshape(-1)
        extent = a.post_extent[rows].astype(np.int64)
        offset = a.post_offset[rows].astype(np.int64)
        valid = extent[:, 0] > 0
        holds_self = valid & np.all((offset <= 0) & (offset + extent - 1 >= 0), axis=1)
        total += rows.size
        usable += int(valid.sum())
        loops += int(holds_self.sum())
        moves_out = (valid & ~holds_self).reshape(chunk.size, M).any(axis=1)
        has_input = valid.reshape(chunk.size, M).any(axis=1)
        outside_goal = ~goal[chunk]
        stuck += int(np.count_nonzero(outside_goal & has_input & ~moves_out))
        no_input += int(np.count_nonzero(outside_goal & ~has_input))
        # Stride over the usable pairs seen so far: a rare usable pair is still sampled.
        pick = np.flatnonzero(valid)
        pick = pick[(usable - pick.size + np.arange(pick.size)) % stride == 0]
        sampled_extent.append(extent[pick])
        sampled_shift.append(np.abs(offset[pick] + 0.5 * (extent[pick] - 1)))
    extent = np.concatenate(sampled_extent) if sampled_extent else np.zeros((0, n))
    shift = np.concatenate(sampled_shift) if sampled_shift else np.zeros((0, n))

    def median(values):
        return np.median(values, axis=0) if values.shape[0] else np.full(n, np.nan)

    half_cell = 0.5 * a.grid.eta + a.measurement_error
    return PostStatistics(
        over="losing cells" if losing.any() else "all cells", cells=int(cells.size),
        inflation=np.max(a.radii, axis=0) / half_cell,
        bound_cells=np.min(2.0 * (a.radii + a.measurement_error), axis=0) / a.grid.eta + 1.0,
        post_cells=median(extent),
        displacement_cells=median(shift), usable_fraction=usable / max(total, 1),
        self_loop_fraction=loops / max(usable, 1), stuck_cells=stuck, no_input_cells=no_input)


def tube_connectivity(tube: Tube, tau: float,
                      reference: Reference | None = None) -> TubeConnectivity:
    """Overlap of consecutive node boxes, motion per ``tau`` along them and, with
    ``reference``, the share of the reference outside the tube."""
    instance_of(tube, "tube_connectivity: tube", Tube)
    steps = np.abs(np.diff(tube.node_states, axis=0))
    width = np.broadcast_to(2.0 * tube.delta, steps.shape)
    ratio = np.zeros(steps.shape)
    np.divide(steps, width, out=ratio, where=width > 0)
    ratio[(width == 0) & (steps > 0)] = np.inf  # a zero-width tube has a gap at every move
    worst = ratio.max(axis=1) if ratio.size else np.zeros(0)
    spacing = float(np.median(np.diff(tube.node_times))) if tube.node_times.size > 1 else 0.0
    gap_ratio = float(worst.max()) if worst.size else 0.0
    dimension = int(np.unravel_index(np.argmax(ratio), ratio.shape)[1]) if ratio.size else 0
    outside = float("nan")
    if reference is not None:
        instance_of(reference, "tube_connectivity: reference", Reference)
        times = np.linspace(tube.node_times[0], tube.node_times[-1],
                            REFERENCE_POINTS_PER_NODE * max(tube.node_times.size - 1, 1) + 1)
        outside = float(np.mean(~tube.contains(reference.x(times).T)))
    return TubeConnectivity(
        node_spacing=spacing, gap_ratio=gap_ratio, gaps=int(np.count_nonzero(worst > 1.0)),
        steps=int(worst.size), worst_dimension=dimension,
        connected_spacing=spacing / gap_ratio if gap_ratio > 0 else float("inf"),
        reference_outside=outside,
        motion_cells=np.median(steps, axis=0) * tau / (spacing * tube.grid.eta)
        if steps.size and spacing > 0 else np.zeros(tube.grid.dim))


def initial_state_report(abstraction: Abstraction, result: SynthesisResult,
                         x0: np.ndarray) -> InitialStateReport:
    """x0's cell: in the domain, winning, and what each input's post does."""
    a = abstraction
    flat = a.grid.point_to_flat(x0[None, :])
    local = int(a.local_index(flat)[0]) if flat[0] >= 0 else -1
    if local < 0:
        return InitialStateReport(x0, False, False, -1)
    if result.winning[local]:
        return InitialStateReport(x0, True, True, int(result.value[local]))
    M = a.num_inputs
    lower, extent = a.post_box(np.full(M, local), np.arange(M))
    valid = extent[:, 0] > 0
    source = a.grid.flat_to_multi(a.domain_cells[[local]])[0].astype(np.int64)
    holds_self = valid & np.all((lower <= source) & (lower + extent - 1 >= source), axis=1)
    winning_multi = a.grid.flat_to_multi(a.domain_cells[result.winning]).astype(np.int64)
    nearest = -1
    if winning_multi.shape[0]:
        nearest = int(np.min(np.max(np.abs(winning_multi - source), axis=1)))
    return InitialStateReport(
        x0, True, False, -1, inputs_leaving=int(np.count_nonzero(~valid)),
        inputs_self_loop=int(np.count_nonzero(holds_self)),
        inputs_meeting_losing=int(np.count_nonzero(valid & ~holds_self)),
        nearest_winning_cells=nearest)
