"""Closed-loop diagrams: plant + controller [+ disturbance source] + loggers, with handles.

``assemble_closed_loop`` wires any controller System whose input port 0 takes
the plant state x and whose output port "u" (else port 0) is the plant input.
``build_tracking_closed_loop`` does it for the two-stage LQR tracker and also
logs its "tracking_error" output x - x_ref(t). ``TrackingClosedLoopFactory``
and ``TrackingJudge`` are the picklable pieces the Monte-Carlo runner needs
for chapter 3 (see diagrams/monte_carlo.py).

Tedrake style: builders return a :class:`ClosedLoop` dataclass holding the
diagram and its parts, so callers reach subsystems without searching by name.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, System
from pydrake.systems.primitives import (
    LogVectorOutput,
    VectorLogSink,
)
from pydrake.trajectories import PiecewisePolynomial

from diagrams.disturbance import BoundedDisturbance
from diagrams.records import RunRecord, Verdict
from systems.errors import DimensionError, ParameterError
from systems.lqr.piecewise import held_after
from systems.lqr.tracker import TwoStageTracker
from systems.plants.plant import Plant

STATE_SIGNAL = "state"
INPUT_SIGNAL = "input"
TRACKING_ERROR_SIGNAL = "tracking_error"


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
        Per-step log of the applied u, if requested (each logger costs about
        15 % of a pendulum run).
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
        """Set the plant's continuous state in the diagram's context."""
        state = self.plant_context(root_context).get_mutable_continuous_state_vector()
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.size != state.size():
            raise DimensionError(f"initial state has {x.size} components, plant has {state.size()}")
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
) -> ClosedLoop:
    """Plant + two-stage LQR tracker (+ its saturation) [+ disturbance] + loggers of x and,
    if asked, of u and of the tracking error x - x_ref(t)."""
    if tracker.num_states != plant.n or tracker.num_inputs != plant.m:
        raise DimensionError(
            f"tracker has n = {tracker.num_states}, m = {tracker.num_inputs}; {plant.name} has "
            f"n = {plant.n}, m = {plant.m}: design the tracker for this plant"
        )
    logged = (TRACKING_ERROR_SIGNAL,) if log_tracking_error else ()
    return assemble_closed_loop(plant, tracker.controller_system(), disturbance,
                                logged_controller_outputs=logged, log_input=log_input)


@dataclass(frozen=True, eq=False)
class TrackingClosedLoopFactory:
    """Picklable recipe of the tracking closed loop; each worker process calls ``build()``.

    Plants pickle by reconstruction (``Plant.__reduce__``), so each worker
    rebuilds its own Drake systems from ``plant``.
    """

    plant: Plant
    tracker: TwoStageTracker
    disturbance: BoundedDisturbance | None = None
    log_input: bool = True
    log_tracking_error: bool = False

    def build(self) -> ClosedLoop:
        return build_tracking_closed_loop(self.plant, self.tracker, self.disturbance,
                                          self.log_input, self.log_tracking_error)


@dataclass(frozen=True, eq=False)
class TrackingJudge:
    """Chapter-3 evaluation of one run.

    Metrics: ``final_error`` = |x(T) - x_f|_2 at the run's end time T;
    ``max_deviation`` = max over integration steps of |x - x_ref(t)|_2 (x_ref
    held at x_f from t_f on), from the logged tracking error or else from the
    logged states and ``x_ref``; ``max_abs_input`` = max over steps of |u|_inf
    (NaN if u is not logged). Success: the run finished and
    final_error <= ``tolerance``.
    """

    goal_state: np.ndarray
    tolerance: float
    x_ref: PiecewisePolynomial | None = None
    metric_names: tuple[str, ...] = ("final_error", "max_deviation", "max_abs_input")

    def __post_init__(self):
        if not self.tolerance > 0:
            raise ParameterError(f"TrackingJudge.tolerance must be > 0, got {self.tolerance}")
        object.__setattr__(self, "goal_state", np.asarray(self.goal_state, dtype=float))

    @classmethod
    def for_tracker(cls, tracker: TwoStageTracker, tolerance: float) -> TrackingJudge:
        """Judge runs against the tracker's goal and reference (held at x_f after t_f)."""
        return cls(goal_state=tracker.x_f, tolerance=tolerance,
                   x_ref=held_after(tracker.x_ref, tracker.x_f))

    def __call__(self, record: RunRecord) -> Verdict:
        final_error = float(np.linalg.norm(record.final_state - self.goal_state))
        if not np.isfinite(final_error):
            final_error = float("inf")
        deviation = _max_column_norm(record.signals, TRACKING_ERROR_SIGNAL, 2)
        states = record.signals.get(STATE_SIGNAL)
        if np.isnan(deviation) and self.x_ref is not None and states is not None:
            if states.times.size:
                gap = states.values - self.x_ref.vector_values(states.times)
                deviation = float(np.max(np.linalg.norm(gap, axis=0)))
        max_input = _max_column_norm(record.signals, INPUT_SIGNAL, np.inf)
        success = (not record.failure) and final_error <= self.tolerance
        return Verdict(success=bool(success), metrics=(final_error, deviation, max_input))


def _max_column_norm(signals: Mapping, name: str, order) -> float:
    if name not in signals or signals[name].values.shape[1] == 0:
        return float("nan")
    return float(np.max(np.linalg.norm(signals[name].values, ord=order, axis=0)))
