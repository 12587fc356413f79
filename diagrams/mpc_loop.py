"""Closed loops of the MPC tracker: plant [+ disturbance] + ``MpcController`` + loggers.

``build_mpc_closed_loop`` wires the plant (``disturbed_drake_system()`` with a
disturbance), an :class:`~systems.mpc.controller.MpcController` and loggers of x, u
and the controller's "solve_log" (:data:`~systems.mpc.controller.LOG_FIELDS`);
:class:`MpcClosedLoopFactory` is the picklable recipe the Monte-Carlo runner and the
worst-case search need (each worker builds its own controller and QP). It refuses a
design made for another plant unless ``allow_identity_mismatch=True``.

:func:`solve_log_summary` reads one run's log: samples solved, failed solves (each
fell back to the two-stage law), the median and largest wall time per solve, its
median CPU time, the
largest slack of the soft state box and path constraints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from diagrams.closed_loop import ClosedLoop, assemble_closed_loop
from diagrams.disturbance import BoundedDisturbance
from diagrams.monte_carlo.records import RunRecord
from systems.mpc.controller import LOG_FIELDS, MpcController
from systems.mpc.design import MpcDesign
from systems.plants.plant import Plant
from systems.validation import instance_of

SOLVE_LOG_SIGNAL = "solve_log"
_FIELD = {name: i for i, name in enumerate(LOG_FIELDS)}


def build_mpc_closed_loop(plant: Plant, design: MpcDesign,
                          disturbance: BoundedDisturbance | None = None, log_input: bool = True,
                          allow_identity_mismatch: bool = False) -> ClosedLoop:
    """Plant [+ disturbance] + MPC tracker + loggers of x, u (if ``log_input``), solve_log.

    Raises
    ------
    DimensionError, IdentityMismatchError
        If ``design`` was made for another plant.
    """
    instance_of(plant, "build_mpc_closed_loop plant", Plant)
    instance_of(design, "build_mpc_closed_loop design", MpcDesign)
    controller = MpcController(design, plant, allow_identity_mismatch)
    controller.set_name("mpc_controller")
    return assemble_closed_loop(plant, controller, disturbance,
                                logged_controller_outputs=(SOLVE_LOG_SIGNAL,),
                                log_input=log_input)


@dataclass(frozen=True, eq=False)
class MpcClosedLoopFactory:
    """Picklable recipe of the MPC closed loop; each worker process calls ``build()``."""

    plant: Plant
    design: MpcDesign
    disturbance: BoundedDisturbance | None = None
    log_input: bool = True
    allow_identity_mismatch: bool = False

    def __post_init__(self):
        instance_of(self.design, "MpcClosedLoopFactory.design", MpcDesign)
        self.design.tracker.check_plant(self.plant, self.allow_identity_mismatch)
        if self.disturbance is not None:
            instance_of(self.disturbance, "MpcClosedLoopFactory.disturbance",
                        BoundedDisturbance)

    def build(self) -> ClosedLoop:
        return build_mpc_closed_loop(self.plant, self.design, self.disturbance, self.log_input,
                                     self.allow_identity_mismatch)


def solve_log_summary(record: RunRecord) -> dict[str, float]:
    """One run's solves: ``steps``, ``failures``, ``solve_median_s``, ``solve_max_s``
    (wall), ``solve_cpu_median_s`` (this process's CPU time), ``iterations_median`` (the
    solver's), ``box_slack_max``, ``path_slack_max`` (NaN without a solve log or before the
    first sample). Each sample is read once (the logger writes every integration step)."""
    names = ("steps", "failures", "solve_median_s", "solve_max_s", "solve_cpu_median_s",
             "iterations_median", "box_slack_max", "path_slack_max")
    log = record.signals.get(SOLVE_LOG_SIGNAL)
    if log is None or log.values.size == 0:
        return dict.fromkeys(names, np.nan)
    values = log.values
    steps = values[_FIELD["steps"]]
    first = np.concatenate([[True], np.diff(steps) > 0])
    per_sample = values[:, first]
    solve = per_sample[_FIELD["solve_s"]]
    return {
        "steps": float(steps[-1]),
        "failures": float(values[_FIELD["failures"], -1]),
        "solve_median_s": float(np.median(solve)),
        "solve_max_s": float(np.max(solve)),
        "solve_cpu_median_s": float(np.median(per_sample[_FIELD["solve_cpu_s"]])),
        "iterations_median": float(np.median(per_sample[_FIELD["iterations"]])),
        "box_slack_max": float(np.nanmax(per_sample[_FIELD["box_slack"]], initial=0.0)),
        "path_slack_max": float(np.nanmax(per_sample[_FIELD["path_slack"]], initial=0.0)),
    }


__all__ = ["MpcClosedLoopFactory", "SOLVE_LOG_SIGNAL", "build_mpc_closed_loop",
           "solve_log_summary"]
