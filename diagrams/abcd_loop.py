"""Closed loops of the abstraction-based controllers: disturbed plant + lookup controller + loggers.

``build_abcd_closed_loop`` wires plant.disturbed_drake_system() (or the
undisturbed plant), a :class:`~systems.abcd.lookup_controller.LookupController`
and a :class:`~diagrams.disturbance.BoundedDisturbance`, logging x, u and the
controller's "status" and "value". It reuses ``diagrams.closed_loop`` (the
``ClosedLoop`` handles) and the Monte-Carlo runner ``diagrams.monte_carlo``:
:class:`AbcdClosedLoopFactory` and :class:`AbcdJudge` are the picklable pieces
that runner needs. Both refuse a controller made for another plant (its
recorded identity, or inputs outside the plant's box) unless
``allow_identity_mismatch=True``.

What is judged. Two verdicts per run, because the abstraction's guarantee
(Theorem 4.1.1) is about the sampled system x(k tau) unless the abstraction was
built with ``AbstractionOptions(inter_sample=True)`` (``Controller.guarantee``):

- the sampled criterion, checked at every sample t = k tau with the
  controller's specification (metric ``sampled_guarantee_met``, 1 or 0):

  - reach / reach_avoid: a goal cell within V(x0) samples, every sample up
    to it in the domain and out of the avoid set (nothing is promised after);
  - reach_stay / reach_avoid_stay: the same, then every later sample in the
    goal;
  - safe: every sample in the domain and out of the avoid set;

- the Monte-Carlo verdict "success": the sampled criterion *and* a clean
  continuous-time run -- no logged integration step over the same horizon
  outside the domain or in the avoid set (``steps_outside_domain``,
  ``steps_in_avoid``). A run that crossed an obstacle or left the domain
  between samples is therefore never a success, whatever was promised.

``guarantee_met`` is the criterion the controller claims: the sampled one for
a sampled controller, the success verdict for an inter-sample one; a 0 there
(with the simulation and the judge's regions right) is a broken guarantee, a
failure with ``sampled_guarantee_met`` = 1 of a sampled controller is not.
The density of the between-samples check is the runner's ``max_step_size``
and is reported (``largest_gap_s``, the longest time between two logged
states).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from diagrams.closed_loop import ClosedLoop, assemble_closed_loop
from diagrams.disturbance import BoundedDisturbance
from diagrams.monte_carlo.records import (
    FAILURE,
    INPUT_SIGNAL,
    STATE_SIGNAL,
    RunRecord,
    Verdict,
)
from systems.abcd.controller import GUARANTEE_CONTINUOUS, GUARANTEE_SAMPLED, Controller
from systems.abcd.grid import UniformGrid
from systems.abcd.lookup_controller import LookupController, LookupControllerOptions
from systems.abcd.synthesis import SPECIFICATIONS
from systems.errors import DimensionError, ParameterError
from systems.plants.plant import Plant
from systems.validation import instance_of, one_of, positive_real

STATUS_SIGNAL = "status"
VALUE_SIGNAL = "value"
SAMPLE_TIME_TOLERANCE = 1e-9
"""Logged times within this of k tau count as the sample at k tau."""


def build_abcd_closed_loop(plant: Plant, controller: Controller,
                           disturbance: BoundedDisturbance | None = None,
                           options: LookupControllerOptions | None = None,
                           allow_identity_mismatch: bool = False) -> ClosedLoop:
    """Plant (disturbed if ``disturbance``) + lookup controller + loggers of x, u, status, value.

    Raises IdentityMismatchError if ``controller`` was made for another plant
    (see ``Controller.check_plant``) and ``allow_identity_mismatch`` is False.
    """
    instance_of(plant, "build_abcd_closed_loop: plant", Plant)
    instance_of(controller, "build_abcd_closed_loop: controller", Controller)
    options = LookupControllerOptions() if options is None else options
    lookup = LookupController(controller, options, plant=plant,
                              allow_identity_mismatch=allow_identity_mismatch)
    lookup.set_name("lookup_controller")
    return assemble_closed_loop(plant, lookup, disturbance,
                                logged_controller_outputs=(STATUS_SIGNAL, VALUE_SIGNAL))


@dataclass(frozen=True, eq=False)
class AbcdClosedLoopFactory:
    """Picklable recipe of the closed loop; each Monte-Carlo worker calls ``build()``.

    Plants pickle by reconstruction (``Plant.__reduce__``). The plant binding
    is checked here, in the caller's process, before any worker starts.
    """

    plant: Plant
    controller: Controller
    disturbance: BoundedDisturbance | None = None
    options: LookupControllerOptions | None = None
    allow_identity_mismatch: bool = False

    def __post_init__(self):
        instance_of(self.plant, "AbcdClosedLoopFactory.plant", Plant)
        instance_of(self.controller, "AbcdClosedLoopFactory.controller", Controller)
        self.controller.check_plant(self.plant, self.allow_identity_mismatch)

    def build(self) -> ClosedLoop:
        return build_abcd_closed_loop(self.plant, self.controller, self.disturbance,
                                      self.options, self.allow_identity_mismatch)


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
    """Verdicts of one run of an abstraction-based controller (see module docstring).

    Metrics: ``goal_sample`` (first sample index in the goal, NaN if never),
    ``samples_outside_domain``, ``samples_in_avoid``, ``samples_left_goal``
    (reach-and-stay: samples after the first goal sample outside the goal),
    ``steps_outside_domain``, ``steps_in_avoid`` (logged integration steps
    between samples), ``logged_states``, ``largest_gap_s``, ``value_at_start``
    (V(x0)), ``sampled_guarantee_met`` (1: no simulator failure, the status
    never "outside", and the criterion of ``specification`` at the samples
    over its horizon; else 0) and ``guarantee_met`` (the claimed guarantee:
    with ``inter_sample`` the success verdict, else ``sampled_guarantee_met``).

    Success (the Monte-Carlo verdict): ``sampled_guarantee_met`` and no logged
    step outside the domain or in the avoid set over the same horizon -- the
    continuous-time outcome, for every controller. ``inter_sample`` says only
    which of the two the controller claims (``Controller.inter_sample``).
    """

    tau: float
    domain: CellRegion
    goal: CellRegion | None = None
    avoid: CellRegion | None = None
    specification: str = "reach"
    inter_sample: bool = False
    metric_names: tuple[str, ...] = ("goal_sample", "samples_outside_domain", "samples_in_avoid",
                                     "samples_left_goal", "steps_outside_domain",
                                     "steps_in_avoid", "logged_states", "largest_gap_s",
                                     "value_at_start", "sampled_guarantee_met", "guarantee_met")

    def __post_init__(self):
        object.__setattr__(self, "tau", positive_real(self.tau, "AbcdJudge.tau"))
        one_of(self.specification, "AbcdJudge.specification", SPECIFICATIONS)
        instance_of(self.domain, "AbcdJudge.domain", CellRegion)
        if self.specification != "safe" and self.goal is None:
            raise ParameterError(f"AbcdJudge: a {self.specification!r} controller is judged "
                                 "against its goal; give goal=CellRegion(...)")

    @classmethod
    def for_controller(cls, controller: Controller, domain: CellRegion,
                       goal: CellRegion | None = None,
                       avoid: CellRegion | None = None) -> AbcdJudge:
        """The judge of ``controller``'s own specification and claimed guarantee."""
        return cls(controller.tau, domain, goal, avoid, controller.specification,
                   controller.inter_sample)

    @property
    def guarantee(self) -> str:
        """The guarantee judged by ``guarantee_met``: ``GUARANTEE_SAMPLED`` or ``_CONTINUOUS``."""
        return GUARANTEE_CONTINUOUS if self.inter_sample else GUARANTEE_SAMPLED

    def __call__(self, record: RunRecord) -> Verdict:
        states = record.signals[STATE_SIGNAL]
        times, x = states.times, states.values.T
        if times.size == 0:
            return Verdict(False, (np.nan,) * len(self.metric_names))
        phase = (times - record.start_time) / self.tau
        at_sample = np.abs(phase - np.round(phase)) * self.tau <= SAMPLE_TIME_TOLERANCE
        k, first = np.unique(np.round(phase[at_sample]).astype(np.int64), return_index=True)
        xs = x[at_sample][first]
        value = record.signals[VALUE_SIGNAL].values.reshape(-1)
        v0 = float(value[0]) if value.size else np.nan
        goal_sample, left_goal = self._goal(k, xs)
        # The horizon of the guarantee: up to the goal for reach, the whole run otherwise.
        reach_only = self.specification in ("reach", "reach_avoid")
        end = goal_sample if reach_only and np.isfinite(goal_sample) else np.inf
        in_horizon = k <= end
        outside = int(np.count_nonzero(~self.domain.contains(xs[in_horizon])))
        in_avoid = self._in_avoid(xs[in_horizon])
        steps = (times - record.start_time) <= end * self.tau + SAMPLE_TIME_TOLERANCE
        steps_outside = int(np.count_nonzero(~self.domain.contains(x[steps])))
        steps_avoid = self._in_avoid(x[steps])
        status = record.signals[STATUS_SIGNAL]
        status_ok = not np.any(status.values.reshape(-1)[
            status.times - record.start_time <= end * self.tau + SAMPLE_TIME_TOLERANCE] < 0)
        sampled = (not record.failure) and status_ok and outside == 0 and in_avoid == 0
        if self.specification != "safe":
            sampled = sampled and np.isfinite(goal_sample) and goal_sample <= v0
        if not reach_only and self.specification != "safe":
            sampled = sampled and left_goal == 0
        success = bool(sampled and steps_outside == 0 and steps_avoid == 0)
        claimed = success if self.inter_sample else bool(sampled)
        gap = float(np.max(np.diff(times))) if times.size > 1 else 0.0
        return Verdict(success, (goal_sample, float(outside), float(in_avoid),
                                 float(left_goal), float(steps_outside), float(steps_avoid),
                                 float(np.count_nonzero(steps)), gap, v0, float(sampled),
                                 float(claimed)))

    def _in_avoid(self, points: np.ndarray) -> int:
        return 0 if self.avoid is None else int(np.count_nonzero(self.avoid.contains(points)))

    def _goal(self, k: np.ndarray, xs: np.ndarray) -> tuple[float, int]:
        """(first goal sample or NaN, samples after it outside the goal)."""
        if self.goal is None:
            return np.nan, 0
        in_goal = self.goal.contains(xs)
        hits = np.flatnonzero(in_goal)
        if hits.size == 0:
            return np.nan, 0
        return float(k[hits[0]]), int(np.count_nonzero(~in_goal[hits[0]:]))


def verdict_label(verdict: str, sampled_guarantee_met: float) -> str:
    """A run's Monte-Carlo verdict for a caption: a "failure" whose samples met the
    specification (it crossed the avoid set or left the domain between samples only) reads
    "failure (sampled guarantee met)"."""
    if verdict == FAILURE and sampled_guarantee_met == 1.0:
        return f"{FAILURE} (sampled guarantee met)"
    return str(verdict)


def winning_cell_centers(controller: Controller, count: int | None,
                         rng: np.random.Generator) -> np.ndarray:
    """Centres of all winning cells (``count`` None) or of ``count`` drawn without replacement."""
    cells = controller.cells
    if count is not None and count < cells.size:
        cells = np.sort(rng.choice(cells, size=int(count), replace=False))
    return controller.grid.centers(cells)


__all__ = ["AbcdClosedLoopFactory", "AbcdJudge", "CellRegion", "INPUT_SIGNAL", "STATE_SIGNAL",
           "build_abcd_closed_loop", "verdict_label", "winning_cell_centers"]
