"""The comparison's raw-measurement baseline: the tracker fed x_ref + C^+ (y - C x_ref).

The loop of ``diagrams.lqg_loop`` with estimator "raw", built here with the raw state
formed by C++ primitives, x_raw = C^+ y + (I - C^+ C) x_ref(t) (x_ref held at x_f after
t_f): ``systems.estimation``'s own raw block builds its constant (I - C^+ C) by
``PiecewisePolynomial.ZeroOrderHold`` of a 3-D array, which pydrake reads along the
wrong axis (the pendulum's (I - C^+ C) = diag(0, 1) becomes 0; the cart-pole's does
not build). The noise sources are added in the same order as there (w, then v), so one
seed draws the same noise as the "exact" and "kalman" loops.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Adder, LogVectorOutput, MatrixGain, TrajectorySource

from diagrams.closed_loop import ClosedLoop
from diagrams.lqg_loop import ESTIMATE_SIGNAL
from diagrams.noise import add_gaussian_noise
from systems.estimation import LqgTracker
from systems.lqr.piecewise import held_after
from systems.plants.plant import Plant
from systems.validation import instance_of


def build_raw_measurement_loop(plant: Plant, lqg: LqgTracker, log_input: bool = True,
                               log_estimate: bool = True) -> ClosedLoop:
    """Plant + w + (y = C x + v) + x_raw + the saturated tracker + loggers of x, u, x_raw."""
    instance_of(lqg, "build_raw_measurement_loop lqg", LqgTracker)
    lqg.check_plant(plant)
    model, tracker = lqg.measurement, lqg.tracker
    builder = DiagramBuilder()
    drake_plant = builder.AddSystem(plant.disturbed_drake_system())
    drake_plant.set_name("plant")
    noise = lqg.process_noise
    w = add_gaussian_noise(builder, noise.simulated_covariance(), noise.interval,
                           "process_noise")
    builder.Connect(w.get_output_port(0), drake_plant.GetInputPort("w"))
    x_port = drake_plant.GetOutputPort("x")
    v = add_gaussian_noise(builder, model.simulated_covariance(), model.noise_interval,
                           "measurement_noise")
    output = builder.AddSystem(MatrixGain(model.C))
    y = builder.AddSystem(Adder(2, model.num_outputs))
    builder.Connect(x_port, output.get_input_port(0))
    builder.Connect(output.get_output_port(0), y.get_input_port(0))
    builder.Connect(v.get_output_port(0), y.get_input_port(1))
    pinv = np.linalg.pinv(model.C)
    measured = builder.AddSystem(MatrixGain(pinv))
    reference = builder.AddSystem(TrajectorySource(held_after(tracker.x_ref, tracker.x_f)))
    rest = builder.AddSystem(MatrixGain(np.eye(plant.n) - pinv @ model.C))
    raw = builder.AddSystem(Adder(2, plant.n))
    raw.set_name("raw_measurement")
    builder.Connect(y.get_output_port(0), measured.get_input_port(0))
    builder.Connect(reference.get_output_port(0), rest.get_input_port(0))
    builder.Connect(measured.get_output_port(0), raw.get_input_port(0))
    builder.Connect(rest.get_output_port(0), raw.get_input_port(1))
    controller = builder.AddSystem(tracker.controller_system())
    controller.set_name("controller")
    builder.Connect(raw.get_output_port(0), controller.GetInputPort("x"))
    control = controller.GetOutputPort("u")
    builder.Connect(control, drake_plant.GetInputPort("u"))
    state_logger = LogVectorOutput(x_port, builder)
    input_logger = LogVectorOutput(control, builder) if log_input else None
    extra = {ESTIMATE_SIGNAL: LogVectorOutput(raw.get_output_port(0), builder)} \
        if log_estimate else {}
    diagram = builder.Build()
    diagram.set_name(f"{plant.name}_raw_measurement_loop")
    return ClosedLoop(diagram=diagram, plant=drake_plant, controller=controller,
                      state_logger=state_logger, input_logger=input_logger, disturbance=w,
                      extra_loggers=extra, has_random_sources=True)


@dataclass(frozen=True, eq=False)
class RawMeasurementLoopFactory:
    """Picklable recipe of :func:`build_raw_measurement_loop`."""

    plant: Plant
    lqg: LqgTracker
    log_input: bool = True
    log_estimate: bool = True

    def __post_init__(self):
        instance_of(self.lqg, "RawMeasurementLoopFactory.lqg", LqgTracker)
        self.lqg.check_plant(self.plant)

    def build(self) -> ClosedLoop:
        return build_raw_measurement_loop(self.plant, self.lqg, self.log_input,
                                          self.log_estimate)
