r"""GAMARA's tube workspace around a reference trajectory (paper Section 4.2, eq. 4.2.1-4.2.2).

.. math::

    \text{Workspace}_{new} = \bigcup_k x_{ref}(t_k) + [-\delta, \delta], \qquad
    \delta_i = n_i \eta_i ,

with nodes t_k every ``node_spacing`` (default tau: GAMARA simulates the
reference with the sampling time, and a coarser spacing would leave gaps
between the boxes). The tube's cells are those meeting some box (the cover
of eq. 4.1.12). The goal is the set of cells inside the box
x_ref(t_f) +- n_goal eta (eq. 4.1.11; GAMARA takes the last tube box,
n_goal = n). Abstraction and synthesis then run on the tube's cells only:
the grid is cropped to the tube's bounding box and the tube is the domain.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from systems.abcd.grid import UniformGrid
from systems.abcd.memory import memory_limit, refuse_if_over
from systems.box import Box
from systems.errors import DimensionError, ParameterError
from systems.trajopt.reference import Reference
from systems.trajopt.reference_gate import check_reference_quality
from systems.validation import finite_array, instance_of, integer, positive_real, real

MAX_NODES = 10**6
"""Most tube nodes: each is one evaluation of x_ref and one box."""


@dataclass(frozen=True)
class TubeOptions:
    """Options of the tube.

    Attributes
    ----------
    eta : ndarray (n,)
        State cell widths.
    radius_cells : ndarray of int (n,)
        n_i of eq. (4.2.2): delta_i = n_i eta_i.
    node_spacing : float
        Time between nodes t_k (use the sampling time tau).
    t_start, t_end : float, optional
        The part of the reference to cover (default all of it).
    goal_radius_cells : ndarray of int (n,), optional
        Goal box half-width in cells around x_ref(t_end); default ``radius_cells``.
    """

    eta: np.ndarray
    radius_cells: np.ndarray
    node_spacing: float
    t_start: float | None = None
    t_end: float | None = None
    goal_radius_cells: np.ndarray | None = None

    def __post_init__(self):
        eta = np.atleast_1d(finite_array(self.eta, "TubeOptions.eta"))
        radius = np.atleast_1d(np.asarray(self.radius_cells))
        if radius.shape != eta.shape:
            raise DimensionError(f"TubeOptions: radius_cells {radius.shape} and eta {eta.shape} "
                                 "must have the same length")
        if np.any(~(eta > 0)):
            raise ParameterError(f"TubeOptions.eta must be > 0, got {eta.tolist()}")
        radius = np.array([integer(r, f"TubeOptions.radius_cells[{i}]", lower=0)
                           for i, r in enumerate(radius.tolist())], dtype=np.int64)
        object.__setattr__(self, "node_spacing", positive_real(
            self.node_spacing, "TubeOptions.node_spacing", fix="use the sampling time tau"))
        for name in ("t_start", "t_end"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, real(getattr(self, name), f"TubeOptions.{name}"))
        goal = radius if self.goal_radius_cells is None else np.atleast_1d(
            np.asarray(self.goal_radius_cells))
        if goal.shape != eta.shape:
            raise ParameterError(f"TubeOptions.goal_radius_cells must be (n,) >= 0, got {goal}")
        goal = np.array([integer(r, f"TubeOptions.goal_radius_cells[{i}]", lower=0)
                         for i, r in enumerate(goal.tolist())], dtype=np.int64)
        object.__setattr__(self, "eta", eta)
        object.__setattr__(self, "radius_cells", radius)
        object.__setattr__(self, "goal_radius_cells", goal)


@dataclass(frozen=True)
class Tube:
    """The tube workspace as a cropped grid with a domain and a goal.

    Attributes
    ----------
    grid : UniformGrid
        The grid over ``state_box`` cropped to the tube's bounding cells.
    domain : ndarray of bool (grid.num_cells,)
        Tube cells.
    goal : ndarray of bool (grid.num_cells,)
        Goal cells (inside the goal box and the tube).
    goal_box : Box
    node_times : ndarray (K,)
    node_states : ndarray (K, n)
    delta : ndarray (n,)
    state_box : Box
        The box the grid was aligned on (the requested X, or the tube's bounding box).
    """

    grid: UniformGrid
    domain: np.ndarray
    goal: np.ndarray
    goal_box: Box
    node_times: np.ndarray
    node_states: np.ndarray
    delta: np.ndarray
    state_box: Box

    @property
    def num_cells(self) -> int:
        return int(np.count_nonzero(self.domain))

    def contains(self, points) -> np.ndarray:
        """Whether points (N, n) lie in a tube cell."""
        flat = self.grid.point_to_flat(points)
        return (flat >= 0) & self.domain[np.maximum(flat, 0)]


def tube_bounding_box(reference: Reference, options: TubeOptions) -> Box:
    """The smallest box holding every node box x_ref(t_k) +- delta (plus half a cell)."""
    _, states = _nodes(reference, options)
    delta = options.radius_cells * options.eta
    return Box(states.min(axis=0) - delta - options.eta, states.max(axis=0) + delta + options.eta)


def build_tube(reference: Reference, options: TubeOptions, state_box: Box | None = None,
               allow_failed_reference: bool = False) -> Tube:
    """The tube of eq. (4.2.1) on the grid over ``state_box`` (default: the tube's bounding box).

    Raises ParameterError if a node box leaves ``state_box`` (then pass
    ``state_box=None`` to use the tube's bounding box), FailedReferenceError if the
    reference's quality is "failed" and not ``allow_failed_reference`` ("acceptable" warns;
    systems/trajopt/reference_gate.py).
    """
    instance_of(reference, "build_tube: reference", Reference)
    check_reference_quality(reference, "build_tube", allow_failed_reference)
    instance_of(options, "build_tube: options", TubeOptions)
    if state_box is not None:
        instance_of(state_box, "build_tube: state_box", Box)
    if options.eta.size != reference.num_states:
        raise DimensionError(f"build_tube: eta has {options.eta.size} entries, the reference has "
                             f"{reference.num_states} states")
    times, states = _nodes(reference, options)
    delta = options.radius_cells * options.eta
    box = tube_bounding_box(reference, options) if state_box is None else state_box
    if box.dim != reference.num_states:
        raise DimensionError(f"build_tube: state_box has dimension {box.dim}, reference "
                             f"{reference.num_states}")
    if not (np.all(box.contains(states - delta)) and np.all(box.contains(states + delta))):
        raise ParameterError(f"build_tube: the tube leaves the state box {box}; pass "
                             "state_box=None to grid the tube's bounding box")
    full = UniformGrid.from_box(box, options.eta)
    lo, hi = _meeting_index_ranges(full, states - delta, states + delta)
    cells = float(np.prod(hi.max(axis=0) - lo.min(axis=0) + 1, dtype=float))
    refuse_if_over(int(cells * 3), memory_limit(None),
                   f"build_tube: the tube's bounding grid of {cells:.3g} cells",
                   "coarsen eta or shorten the covered part of the reference")
    grid = full.crop(lo.min(axis=0), hi.max(axis=0))
    base = lo.min(axis=0)
    domain = np.zeros(grid.shape, dtype=bool)
    for a, b in zip(lo - base, hi - base, strict=True):
        domain[tuple(slice(int(a[j]), int(b[j]) + 1) for j in range(grid.dim - 1, -1, -1))] = True
    domain = domain.reshape(-1)
    goal_box = Box.around(states[-1], options.goal_radius_cells * options.eta)
    goal = grid.cells_inside(goal_box) & domain
    if not goal.any():
        raise ParameterError(f"build_tube: no cell fits inside the goal box {goal_box}; raise "
                             "goal_radius_cells")
    return Tube(grid=grid, domain=domain, goal=goal, goal_box=goal_box, node_times=times,
                node_states=states, delta=delta, state_box=box)


def _nodes(reference: Reference, options: TubeOptions) -> tuple[np.ndarray, np.ndarray]:
    t0 = reference.t0 if options.t_start is None else float(options.t_start)
    t1 = reference.t_f if options.t_end is None else float(options.t_end)
    if not (reference.t0 <= t0 < t1 <= reference.t_f + 1e-12):
        raise ParameterError(f"build_tube: need {reference.t0} <= t_start = {t0} < t_end = {t1} "
                             f"<= {reference.t_f}")
    count = int(np.floor((t1 - t0) / options.node_spacing + 1e-9))
    if count + 1 > MAX_NODES:
        raise ParameterError(
            f"build_tube: node_spacing = {options.node_spacing:g} s over [{t0:g}, {t1:g}] makes "
            f"{count + 1:.3g} nodes (about {(count + 1) * 1e-5:.3g} s of reference evaluations "
            f"and a box each), more than {MAX_NODES:.0e}; use node_spacing = tau, the sampling "
            "time (a finer spacing adds no cells)")
    times = t0 + options.node_spacing * np.arange(count + 1)
    if times[-1] < t1 - 1e-12:
        times = np.append(times, t1)
    trajectory = reference.state_trajectory()
    states = np.array([trajectory.value(t).reshape(-1) for t in times])
    return times, states


def _meeting_index_ranges(grid: UniformGrid, lower, upper) -> tuple[np.ndarray, np.ndarray]:
    """Per box (rows), the multi-index range of the cells that meet it (clipped to the grid)."""
    lo = np.ceil((lower - 0.5 * grid.eta - grid.origin) / grid.eta - 1e-9).astype(np.int64)
    hi = np.floor((upper + 0.5 * grid.eta - grid.origin) / grid.eta + 1e-9).astype(np.int64)
    return np.clip(lo, 0, grid.counts - 1), np.clip(hi, 0, grid.counts - 1)
