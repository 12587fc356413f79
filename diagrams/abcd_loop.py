"""Closed loops of the abstraction-based controllers: disturbed plant + lookup controller + loggers.

``build_abcd_closed_loop`` wires plant.disturbed_drake_system() (or the
undisturbed plant), a :class:`~systems.abcd.lookup_controller.LookupController`
and a :class:`~diagrams.disturbance.BoundedDisturbance`, logging x, u and the
controller's "status" and "value". It reuses ``diagrams.closed_loop`` (the
``ClosedLoop`` handles) and the Monte-Carlo runner ``diagrams.monte_carlo``:
:class:`AbcdClosedLoopFactory` and :class:`AbcdJudge` are the picklable pieces
that runner needs.

What is judged, and why at the sampling instants: the abstraction's
guarantee (Theorem 4.1.1) is about the sampled system x(k tau). The judge
checks, at every sample t = k tau, that x is in the domain (tube / safe set)
and never in the avoid set, and that a goal cell is reached within the
initial cell's value V(x0) samples; it also counts the integration steps
between samples that lie outside the domain (reported, not guaranteed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from diagrams.closed_loop import INPUT_SIGNAL, STATE_SIGNAL, ClosedLoop, assemble_closed_loop
from diagrams.disturbance import BoundedDisturbance
from diagrams.records import RunRecord, Verdict
from systems.abcd.controller import Controller
from systems.abcd.grid import UniformGrid
from systems.abcd.lookup_controller import LookupController, LookupControllerOptions
from systems.errors import DimensionError, ParameterError
from systems.plants.plant import Plant

STATUS_SIGNAL = "status"
VALUE_SIGNAL = "value"
SAMPLE_TIME_TOLERANCE = 1e-9
"""Logged times within this of k tau count as the sample at k tau."""


def build_abcd_closed_loop(plant: Plant, controller: Controller,
                           disturbance: BoundedDisturbance | None = None,
                           options: LookupControllerOptions | None = None) -> ClosedLoop:
    """Plant (disturbed if ``disturbance``) + lookup controller + loggers of x, u, status, value."""
    options = LookupControllerOptions() if options is None else options
    if controller.grid.dim != plant.n or controller.inputs.shape[1] != plant.m:
        raise DimensionError(f"controller is for n = {controller.grid.dim}, m = "
                             f"{controller.inputs.shape[1]}; {plant.name} has n = {plant.n}, "
                             f"m = {plant.m}")
    lookup = LookupController(controller, options)
    lookup.set_name("lookup_controller")
    return assemble_closed_loop(plant, lookup, disturbance,
                                logged_controller_outputs=(STATUS_SIGNAL, VALUE_SIGNAL))


@dataclass(frozen=True, eq=False)
class AbcdClosedLoopFactory:
    """Picklable recipe of the closed loop; each Monte-Carlo worker calls ``build()``.

    Plants pickle by reconstruction (``Plant.__reduce__``).
    """

    plant: Plant
    controller: Controller
    disturbance: BoundedDisturbance | None = None
    options: LookupControllerOptions | None = None

    def build(self) -> ClosedLoop:
        return build_abcd_closed_loop(self.plant, self.controller, self.disturbance,
                                      self.options)


@dataclass(frozen=True, eq=False)
class CellRegion:
    """A set of grid cells as plain data (picklable): ``mask`` over ``grid``'s cells."""

    grid: UniformGrid
    mask: np.ndarray

    def __post_init__(self):
        mask = np.asarray(self.mask, dtype=bool).reshape(-1)
        if mask.size != self.grid.num_cells:
            raise DimensionError(f"CellRegion: mask has {mask.size} entries, grid has "
                                 f"{self.grid.num_cells} cells")
        object.__setattr__(self, "mask", mask)

    def contains(self, points) -> np.ndarray:
        flat = self.grid.point_to_flat(np.atleast_2d(points))
        return (flat >= 0) & self.mask[np.maximum(flat, 0)]


@dataclass(frozen=True, eq=False)
class AbcdJudge:
    """Verdict of one run of an abstraction-based controller (see module docstring).

    Metrics: ``goal_sample`` (first sample index in the goal, NaN if never),
    ``samples_outside_domain``, ``samples_in_avoid``, ``steps_outside_domain``
    (integration steps between samples), ``value_at_start`` (V(x0)).
    Success: no simulator failure, every sample in the domain and out of the
    avoid set, status never "outside", and, if ``goal`` is given, a goal
    sample no later than V(x0).
    """

    tau: float
    domain: CellRegion
    goal: CellRegion | None = None
    avoid: CellRegion | None = None
    metric_names: tuple[str, ...] = ("goal_sample", "samples_outside_domain", "samples_in_avoid",
                                     "steps_outside_domain", "value_at_start")

    def __post_init__(self):
        if not self.tau > 0:
            raise ParameterError(f"AbcdJudge.tau must be > 0, got {self.tau}")

    def __call__(self, record: RunRecord) -> Verdict:
        states = record.signals[STATE_SIGNAL]
        times, x = states.times, states.values.T
        if times.size == 0:
            return Verdict(False, (np.nan,) * len(self.metric_names))
        phase = (times - record.start_time) / self.tau
        at_sample = np.abs(phase - np.round(phase)) * self.tau <= SAMPLE_TIME_TOLERANCE
        k = np.round(phase[at_sample]).astype(np.int64)
        k, first = np.unique(k, return_index=True)
        xs = x[at_sample][first]
        outside = int(np.count_nonzero(~self.domain.contains(xs)))
        steps_outside = int(np.count_nonzero(~self.domain.contains(x)))
        in_avoid = 0 if self.avoid is None else int(np.count_nonzero(self.avoid.contains(xs)))
        status = record.signals[STATUS_SIGNAL].values.reshape(-1)
        value = record.signals[VALUE_SIGNAL].values.reshape(-1)
        v0 = float(value[0]) if value.size else np.nan
        goal_sample = np.nan
        if self.goal is not None:
            hits = np.flatnonzero(self.goal.contains(xs))
            goal_sample = float(k[hits[0]]) if hits.size else np.nan
        success = (not record.failure) and outside == 0 and in_avoid == 0 \
            and not np.any(status < 0)
        if self.goal is not None:
            success = success and np.isfinite(goal_sample) and goal_sample <= v0
        return Verdict(bool(success), (goal_sample, float(outside), float(in_avoid),
                                       float(steps_outside), v0))


def winning_cell_centers(controller: Controller, count: int | None,
                         rng: np.random.Generator) -> np.ndarray:
    """Centres of all winning cells (``count`` None) or of ``count`` drawn without replacement."""
    cells = controller.cells
    if count is not None and count < cells.size:
        cells = np.sort(rng.choice(cells, size=int(count), replace=False))
    return controller.grid.centers(cells)


__all__ = ["AbcdClosedLoopFactory", "AbcdJudge", "CellRegion", "INPUT_SIGNAL", "STATE_SIGNAL",
           "build_abcd_closed_loop", "winning_cell_centers"]
