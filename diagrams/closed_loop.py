"""Closed-loop diagrams: plant + controller [+ disturbance source] + loggers, with handles.

``assemble_closed_loop`` wires any controller System whose input port 0 takes
the plant state x and whose output port "u" (else port 0) is the plant input.
``build_tracking_closed_loop`` does it for the two-stage LQR tracker and also
logs its "tracking_error" output x - x_ref(t); it refuses a tracker designed
for another plant (``TwoStageTracker.check_plant``: n, m and the plant's
identity, e.g. a pendulum of another mass) unless
``allow_identity_mismatch=True``. ``TrackingClosedLoopFactory`` and
``TrackingJudge`` (diagrams/tracking_judge.py) are the picklable pieces the
Monte-Carlo runner needs for chapter 3 (see diagrams/monte_carlo/).

Tedrake style: builders return a :class:`ClosedLoop` dataclass holding the
diagram and its parts, so callers reach subsystems without searching by name.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, System
from pydrake.systems.primitives import (
    LogVectorOutput,
    VectorLogSink,
)

from diagrams.disturbance import BoundedDisturbance
from diagrams.monte_carlo.records import INPUT_SIGNAL, STATE_SIGNAL, TRACKING_ERROR_SIGNAL
from systems.errors import DimensionError, ParameterError
from systems.lqr.tracker import TwoStageTracker
from systems.plants.plant import Plant
from systems.validation import instance_of


@dataclass(eq=False)
class ClosedLoop:
    """A built closed loop and handles to its parts.

    Attributes
    ----------
    diagram : Diagram
    plant : System
        The Drake plant; its continuous state is the state x the runner sets.
    controller : System
    state_logger : VectorLogSink
        Per-step log of x.
    input_logger : VectorLogSink or None
        Per-step log of the applied u, if requested (each logger adds work
        to every step of every run).
    saturation : System or None
        The Saturation inside the controller, if any.
    disturbance : System or None
        The disturbance source feeding the plant's "w" port, if any.
    extra_loggers : dict
        More per-step logs by signal name (e.g. "tracking_error").
    has_random_sources : bool
        True if the diagram must be seeded per run (``SetRandomContext``).
    """

    diagram: Diagram
    plant: System
    controller: System
    state_logger: VectorLogSink
    input_logger: VectorLogSink | None = None
    saturation: System | None = None
    disturbance: System | None = None
    extra_loggers: dict[str, VectorLogSink] = field(default_factory=dict)
    has_random_sources: bool = False

    def loggers(self) -> dict[str, VectorLogSink]:
        """Every logger by signal name: "state", "input" (if logged) and the extra ones."""
        loggers = {STATE_SIGNAL: self.state_logger}
        if self.input_logger is not None:
            loggers[INPUT_SIGNAL] = self.input_logger
        return {**loggers, **self.extra_loggers}

    def plant_context(self, root_context: Context) -> Context:
        return self.plant.GetMyMutableContextFromRoot(root_context)

    def set_state(self, root_context: Context, x) -> None:
        """Set the plant's continuous state in the diagram's context (finite, of the right size:
        Drake's integrator never returns from a NaN state)."""
        state = self.plant_context(root_context).get_mutable_continuous_state_vector()
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.size != state.size():
            raise DimensionError(f"initial state has {x.size} components, plant has {state.size()}")
        if not np.all(np.isfinite(x)):
            raise ParameterError(f"initial state {x.tolist()} is not finite")
        state.SetFromVector(x)

    def get_state(self, root_context: Context) -> np.ndarray:
        return self.plant_context(root_context).get_continuous_state_vector().CopyToVector()


def assemble_closed_loop(
    plant: Plant,
    controller: System,
    disturbance: BoundedDisturbance | None = None,
    logged_controller_outputs: Sequence[str] = (),
    log_input: bool = True,
) -> ClosedLoop:
    """Close the loop x -> controller -> u -> plant, with per-step loggers.

    Parameters
    ----------
    plant : Plant
        With a disturbance, its ``disturbed_drake_system()`` (ports "u", "w")
        is used; else ``drake_system()``.
    controller : System
        Input port 0 takes x; output port "u" (or port 0 if there is none) is u.
    disturbance : BoundedDisturbance, optional
    logged_controller_outputs : sequence of str
        Names of further controller output ports to log (per step).
    log_input : bool
        Log u per step (x is always logged).
    """
    instance_of(plant, "assemble_closed_loop plant", Plant)
    instance_of(controller, "assemble_closed_loop controller", System)
    if disturbance is not None:
        instance_of(disturbance, "assemble_closed_loop disturbance", BoundedDisturbance)
    for name in logged_controller_outputs:
        if not controller.HasOutputPort(name):
            raise ParameterError(f"assemble_closed_loop: the controller has no output port "
                                 f"{name!r} to log")
    if controller.num_input_ports() < 1:
        raise ParameterError("assemble_closed_loop: the controller needs an input port 0 for x")
    builder = DiagramBuilder()
    source = None
    if disturbance is not None:
        if disturbance.bound.size != plant.n:
            raise DimensionError(
                f"disturbance bound has {disturbance.bound.size} components, plant n = {plant.n}"
            )
        drake_plant = builder.AddSystem(plant.disturbed_drake_system())
        source = disturbance.add_to(builder)
        builder.Connect(source.get_output_port(0), drake_plant.GetInputPort("w"))
        plant_input = drake_plant.GetInputPort("u")
    else:
        drake_plant = builder.AddSystem(plant.drake_system())
        plant_input = drake_plant.get_input_port(0)
    builder.AddSystem(controller)
    control = (controller.GetOutputPort("u") if controller.HasOutputPort("u")
               else controller.get_output_port(0))
    builder.Connect(drake_plant.get_output_port(0), controller.get_input_port(0))
    builder.Connect(control, plant_input)
    state_logger = LogVectorOutput(drake_plant.get_output_port(0), builder)
    state_logger.set_name("state_logger")
    input_logger = None
    if log_input:
        input_logger = LogVectorOutput(control, builder)
        input_logger.set_name("input_logger")
    extra = {}
    for name in logged_controller_outputs:
        extra[name] = LogVectorOutput(controller.GetOutputPort(name), builder)
        extra[name].set_name(f"{name}_logger")
    diagram = builder.Build()
    diagram.set_name(f"{plant.name}_closed_loop")
    saturation = None
    if isinstance(controller, Diagram) and controller.HasSubsystemNamed("saturation"):
        saturation = controller.GetSubsystemByName("saturation")
    return ClosedLoop(diagram=diagram, plant=drake_plant, controller=controller,
                      state_logger=state_logger, input_logger=input_logger,
                      saturation=saturation, disturbance=source, extra_loggers=extra,
                      has_random_sources=source is not None)


def build_tracking_closed_loop(
    plant: Plant,
    tracker: TwoStageTracker,
    disturbance: BoundedDisturbance | None = None,
    log_input: bool = True,
    log_tracking_error: bool = True,
    allow_identity_mismatch: bool = False,
) -> ClosedLoop:
    """Plant + two-stage LQR tracker (+ its saturation) [+ disturbance] + loggers of x and,
    if asked, of u and of the tracking error x - x_ref(t).

    Raises
    ------
    DimensionError, IdentityMismatchError
        If the tracker was designed for another plant (``TwoStageTracker.check_plant``).
    """
    instance_of(tracker, "build_tracking_closed_loop tracker", TwoStageTracker)
    tracker.check_plant(plant, allow_identity_mismatch)
    logged = (TRACKING_ERROR_SIGNAL,) if log_tracking_error else ()
    return assemble_closed_loop(plant, tracker.controller_system(), disturbance,
                                logged_controller_outputs=logged, log_input=log_input)


@dataclass(frozen=True, eq=False)
class TrackingClosedLoopFactory:
    """Picklable recipe of the tracking closed loop; each worker process calls ``build()``.

    Plants pickle by reconstruction (``Plant.__reduce__``), so each worker
    rebuilds its own Drake systems from ``plant``. The tracker is checked
    against the plant on construction (see ``build_tracking_closed_loop``).
    """

    plant: Plant
    tracker: TwoStageTracker
    disturbance: BoundedDisturbance | None = None
    log_input: bool = True
    log_tracking_error: bool = False
    allow_identity_mismatch: bool = False

    def __post_init__(self):
        instance_of(self.tracker, "TrackingClosedLoopFactory.tracker", TwoStageTracker)
        self.tracker.check_plant(self.plant, self.allow_identity_mismatch)
        if self.disturbance is not None:
            instance_of(self.disturbance, "TrackingClosedLoopFactory.disturbance",
                        BoundedDisturbance)

    def build(self) -> ClosedLoop:
        return build_tracking_closed_loop(self.plant, self.tracker, self.disturbance,
                                          self.log_input, self.log_tracking_error,
                                          self.allow_identity_mismatch)


__all__ = ["ClosedLoop", "TrackingClosedLoopFactory", "assemble_closed_loop",
           "build_tracking_closed_loop"]
