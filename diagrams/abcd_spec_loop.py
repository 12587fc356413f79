"""Closed loops of automaton-carrying controllers, and the judge of the specification itself.

``build_product_closed_loop`` wires the (disturbed) plant, a
:class:`~systems.abcd.product_lookup_controller.ProductLookupController` (which
keeps the automaton state q as discrete state) and loggers of x, u, q, status and
value (``diagrams.closed_loop``). :class:`ProductClosedLoopFactory` and
:class:`SpecificationJudge` are the picklable pieces the Monte-Carlo runner needs.

What is judged, from the logged continuous trajectory only (never from the
controller's q): the samples x(k tau) are read against the regions' boxes and
matched to the specification (``systems.abcd.specification_check``): the regions
visited in order, the acceptances (completed sequence; rounds of a recurrence),
the avoided regions at every sample and every logged step.

- ``sampled_guarantee_met``: no simulator failure, the controller never lost its
  winning product state before acceptance (status -1), the first acceptance within
  V(q_0, x_0) samples, for a recurrence the k-th within V(q_0, x_0) + (k - 1)
  ``round_bound`` (max V + 1) samples for every k the run holds
  (``RunCheck.meets``), and no sample in an avoided region;
- success (the Monte-Carlo verdict): that, and no logged step in an avoided region
  or outside the grid up to acceptance (co-safe) or over the run (recurrence);
- ``guarantee_met``: what the controller claims (success with ``inter_sample``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from diagrams.abcd_loop import SAMPLE_TIME_TOLERANCE, STATUS_SIGNAL, VALUE_SIGNAL
from diagrams.closed_loop import ClosedLoop, assemble_closed_loop
from diagrams.disturbance import BoundedDisturbance
from diagrams.monte_carlo.records import STATE_SIGNAL, RunRecord, Verdict
from systems.abcd.grid import UniformGrid
from systems.abcd.lookup_controller import LookupControllerOptions
from systems.abcd.product_controller import ProductController
from systems.abcd.product_lookup_controller import ProductLookupController
from systems.abcd.specification import Specification
from systems.abcd.specification_check import check_run
from systems.errors import ParameterError
from systems.plants.plant import Plant
from systems.validation import instance_of, positive_integer, positive_real

AUTOMATON_SIGNAL = "automaton_state"


def build_product_closed_loop(plant: Plant, controller: ProductController,
                              disturbance: BoundedDisturbance | None = None,
                              options: LookupControllerOptions | None = None,
                              allow_identity_mismatch: bool = False) -> ClosedLoop:
    """Plant (disturbed if ``disturbance``) + product lookup controller + loggers of x, u, q,
    status and value. Refuses a controller made for another plant."""
    instance_of(plant, "build_product_closed_loop: plant", Plant)
    instance_of(controller, "build_product_closed_loop: controller", ProductController)
    lookup = ProductLookupController(controller, options, plant=plant,
                                     allow_identity_mismatch=allow_identity_mismatch)
    lookup.set_name("product_lookup_controller")
    return assemble_closed_loop(plant, lookup, disturbance, logged_controller_outputs=(
        AUTOMATON_SIGNAL, STATUS_SIGNAL, VALUE_SIGNAL))


@dataclass(frozen=True, eq=False)
class ProductClosedLoopFactory:
    """Picklable recipe of the closed loop; each Monte-Carlo worker calls ``build()``."""

    plant: Plant
    controller: ProductController
    disturbance: BoundedDisturbance | None = None
    options: LookupControllerOptions | None = None
    allow_identity_mismatch: bool = False

    def __post_init__(self):
        instance_of(self.plant, "ProductClosedLoopFactory.plant", Plant)
        instance_of(self.controller, "ProductClosedLoopFactory.controller", ProductController)
        self.controller.check_plant(self.plant, self.allow_identity_mismatch)

    def build(self) -> ClosedLoop:
        return build_product_closed_loop(self.plant, self.controller, self.disturbance,
                                         self.options, self.allow_identity_mismatch)


@dataclass(frozen=True, eq=False)
class SpecificationJudge:
    """Verdicts of one run against the specification itself (module docstring).

    Metrics: ``first_acceptance`` (sample index, NaN if never), ``acceptances``,
    ``largest_gap`` (samples between two acceptances), ``samples_in_avoid``,
    ``steps_in_avoid``, ``steps_outside_grid``, ``samples_lost`` (status -1 before
    acceptance, or ever for a recurrence), ``value_at_start``, ``final_automaton_state``
    (the controller's, for the record only), ``sampled_guarantee_met``, ``guarantee_met``.
    """

    tau: float
    specification: Specification
    grid: UniformGrid
    round_bound: int
    inter_sample: bool = False
    metric_names: tuple[str, ...] = ("first_acceptance", "acceptances", "largest_gap",
                                     "samples_in_avoid", "steps_in_avoid", "steps_outside_grid",
                                     "samples_lost", "value_at_start", "final_automaton_state",
                                     "sampled_guarantee_met", "guarantee_met")

    def __post_init__(self):
        object.__setattr__(self, "tau", positive_real(self.tau, "SpecificationJudge.tau"))
        instance_of(self.specification, "SpecificationJudge.specification", Specification)
        instance_of(self.grid, "SpecificationJudge.grid", UniformGrid)
        positive_integer(self.round_bound, "SpecificationJudge.round_bound")

    @classmethod
    def for_controller(cls, controller: ProductController,
                       specification: Specification) -> SpecificationJudge:
        """The judge of ``controller``'s promise on ``specification`` (its own)."""
        instance_of(controller, "SpecificationJudge.for_controller: controller",
                    ProductController)
        if specification.condition != controller.condition or \
                specification.num_states != controller.num_states:
            raise ParameterError("SpecificationJudge: the specification is not the "
                                 "controller's; pass the one it was synthesized for")
        finite = controller.value[controller.value >= 0]
        bound = int(finite.max()) + 1 if finite.size else 1
        return cls(controller.tau, specification, controller.grid, bound,
                   controller.inter_sample)

    def __call__(self, record: RunRecord) -> Verdict:
        states = record.signals[STATE_SIGNAL]
        times, x = states.times, states.values.T
        if times.size == 0:
            return Verdict(False, (np.nan,) * len(self.metric_names))
        phase = (times - record.start_time) / self.tau
        at_sample = np.abs(phase - np.round(phase)) * self.tau <= SAMPLE_TIME_TOLERANCE
        _, first = np.unique(np.round(phase[at_sample]).astype(np.int64), return_index=True)
        xs = x[at_sample][first]
        check = check_run(self.specification, xs, x, phase)
        co_safe = self.specification.condition == "co_safe"
        end = check.first_acceptance if co_safe and check.rounds else np.inf
        steps = phase <= end + SAMPLE_TIME_TOLERANCE / self.tau
        outside_grid = int(np.count_nonzero(self.grid.point_to_flat(x[steps]) < 0))
        status = record.signals[STATUS_SIGNAL]
        status_phase = (status.times - record.start_time) / self.tau
        lost = int(np.count_nonzero(status.values.reshape(-1)[
            status_phase <= end + SAMPLE_TIME_TOLERANCE / self.tau] < 0))
        value = record.signals[VALUE_SIGNAL].values.reshape(-1)
        v0 = float(value[0]) if value.size else np.nan
        q = record.signals[AUTOMATON_SIGNAL].values.reshape(-1)
        sampled = (not record.failure) and lost == 0 and np.isfinite(v0) and \
            check.meets(v0, self.round_bound, between_samples=False)
        success = bool(sampled and check.states_in_avoid == 0 and outside_grid == 0)
        claimed = success if self.inter_sample else bool(sampled)
        return Verdict(success, (check.first_acceptance, float(check.rounds),
                                 check.largest_gap, float(check.samples_in_avoid),
                                 float(check.states_in_avoid), float(outside_grid),
                                 float(lost), v0, float(q[-1]) if q.size else np.nan,
                                 float(sampled), float(claimed)))


__all__ = ["AUTOMATON_SIGNAL", "ProductClosedLoopFactory", "SpecificationJudge",
           "build_product_closed_loop"]
