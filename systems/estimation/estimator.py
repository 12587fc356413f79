"""The estimators as Drake systems: inputs "y" (p) and "u" (m), output "x_hat" (n).

- :func:`kalman_estimator_system` builds the filter of a
  :class:`~systems.estimation.kalman_design.KalmanFilterDesign`:

  * continuous measurement: a Diagram of C++ systems only, the plant's
    ``disturbed_drake_system()`` driven by w = L(t) (y - h(x̂)) (a stateless
    TrajectoryAffineSystem with L(t), held at L_inf from t_f on; h the measurement's
    ``drake_system()``), so that x̂' = f(x̂, u) + L(t) (y - h(x̂)), h(x̂) = C x̂ when linear;
  * sampled measurement: :class:`SampledKalmanFilter`, a LeafSystem with continuous state
    x̂ (x̂' = f(x̂, u)) and a periodic unrestricted update x̂ <- x̂ + M_k (y - h(x̂)) at
    t_k = t0 + k T_s.

  Its state is x̂; the default state is not x̂(t0): set it with :func:`set_estimate`
  (the LQG closed loop does, on every run).
- :func:`raw_measurement_system` is the filter-less baseline: the measured components taken
  as they come, the others from the reference,
  x_raw = x_ref(t) + C^+ (y - C x_ref(t)) (C^+ the pseudo-inverse), with no state.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import Adder, MatrixGain, PassThrough, TrajectoryAffineSystem
from pydrake.trajectories import PiecewisePolynomial

from systems.errors import DimensionError
from systems.estimation.kalman_design import KalmanFilterDesign
from systems.lqr.piecewise import affine_combination, held_after, scaled
from systems.plants.plant import Plant
from systems.validation import instance_of

ESTIMATE_PORT = "x_hat"
MEASUREMENT_PORT = "y"
INPUT_PORT = "u"
MODEL_NAME = "estimator_model"
"""The name of the subsystem whose continuous state is x̂ (continuous measurement)."""


class SampledKalmanFilter(LeafSystem):
    """x̂' = f(x̂, u) between samples; x̂ <- x̂ + M_k (y - C x̂) at t_k (module docstring)."""

    def __init__(self, plant: Plant, design: KalmanFilterDesign):
        super().__init__()
        self._plant, self._design = plant, design
        self._measurement = design.measurement
        period = design.measurement.sample_period
        self._y = self.DeclareVectorInputPort(MEASUREMENT_PORT, design.measurement.num_outputs)
        self._u = self.DeclareVectorInputPort(INPUT_PORT, plant.m)
        self.DeclareContinuousState(BasicVector(design.initial_estimate))
        self.DeclareVectorOutputPort(ESTIMATE_PORT, plant.n, self._output,
                                     prerequisites_of_calc={self.xc_ticket()})
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, float(np.mod(design.t0, period)),
                                                    self._update)

    def DoCalcTimeDerivatives(self, context, derivatives):
        x_hat = context.get_continuous_state_vector().CopyToVector()
        u = self._u.Eval(context)
        derivatives.get_mutable_vector().SetFromVector(self._plant.f(x_hat, u))

    def _output(self, context, output):
        output.SetFromVector(context.get_continuous_state_vector().CopyToVector())

    def _update(self, context, state):
        x_hat = context.get_continuous_state_vector().CopyToVector()
        innovation = self._y.Eval(context) - self._measurement.output(x_hat)
        corrected = x_hat + self._design.gain(context.get_time()) @ innovation
        state.get_mutable_continuous_state().get_mutable_vector().SetFromVector(corrected)


def kalman_estimator_system(plant: Plant, design: KalmanFilterDesign):
    """The two-stage Kalman filter of ``design`` on ``plant``'s model (module docstring).

    Returns
    -------
    System
        Inputs "y", "u"; output "x_hat". A Diagram (continuous) or a SampledKalmanFilter.

    Raises
    ------
    DimensionError
        If the design's sizes differ from the plant's.
    """
    instance_of(plant, "kalman_estimator_system plant", Plant)
    instance_of(design, "kalman_estimator_system design", KalmanFilterDesign)
    if design.num_states != plant.n:
        raise DimensionError(f"the filter design has n = {design.num_states}; {plant.name} has "
                             f"n = {plant.n}: design it for this plant")
    if design.sampled:
        system = SampledKalmanFilter(plant, design)
        system.set_name("sampled_kalman_filter")
        return system
    return _continuous_filter(plant, design)


def _continuous_filter(plant: Plant, design: KalmanFilterDesign) -> Diagram:
    p = design.measurement.num_outputs
    builder = DiagramBuilder()
    model = builder.AddSystem(plant.disturbed_drake_system())
    model.set_name(MODEL_NAME)
    predicted = builder.AddSystem(design.measurement.drake_system())
    predicted.set_name("h")
    negated = builder.AddSystem(MatrixGain(-np.eye(p)))
    negated.set_name("minus_h")
    innovation = builder.AddSystem(Adder(2, p))
    innovation.set_name("innovation")
    gain = builder.AddSystem(_stateless_gain(held_after(design.gain_trajectory,
                                                        design.steady_gain)))
    gain.set_name("kalman_gain")
    builder.Connect(model.GetOutputPort("x"), predicted.get_input_port(0))
    builder.Connect(predicted.get_output_port(0), negated.get_input_port(0))
    builder.Connect(negated.get_output_port(0), innovation.get_input_port(1))
    builder.Connect(innovation.get_output_port(0), gain.get_input_port(0))
    builder.Connect(gain.get_output_port(0), model.GetInputPort("w"))
    builder.ExportInput(innovation.get_input_port(0), MEASUREMENT_PORT)
    builder.ExportInput(model.GetInputPort("u"), INPUT_PORT)
    builder.ExportOutput(model.GetOutputPort("x"), ESTIMATE_PORT)
    diagram = builder.Build()
    diagram.set_name("kalman_filter")
    return diagram


def set_estimate(system, root_context: Context, x_hat) -> None:
    """Set x̂ of ``system`` (built by :func:`kalman_estimator_system`, inside any diagram)
    in the root context of the diagram that holds it."""
    x_hat = np.asarray(x_hat, dtype=float).reshape(-1)
    owner = system.GetSubsystemByName(MODEL_NAME) if isinstance(system, Diagram) \
        and system.HasSubsystemNamed(MODEL_NAME) else system
    owner.GetMyMutableContextFromRoot(root_context).get_mutable_continuous_state_vector() \
        .SetFromVector(x_hat)


def raw_measurement_system(x_ref: PiecewisePolynomial, x_f, C, num_inputs: int) -> Diagram:
    """x_raw = x_ref(t) + C^+ (y - C x_ref(t)), x_ref held at x_f after its end; input "y",
    an unused input "u" of ``num_inputs`` (the same ports as the filter), output "x_hat"."""
    C = np.asarray(C, dtype=float)
    pinv = np.linalg.pinv(C)
    projector = np.eye(C.shape[1]) - pinv @ C
    held = held_after(x_ref, x_f)
    breaks = [held.start_time(), held.end_time()]
    constant = PiecewisePolynomial.ZeroOrderHold(breaks, np.stack([projector, projector], -1))
    offset = affine_combination([scaled(held, 0.0)], [(constant, held)])
    builder = DiagramBuilder()
    law = builder.AddSystem(_stateless_affine(PiecewisePolynomial(pinv), offset))
    law.set_name("raw_measurement")
    unused = builder.AddSystem(PassThrough(int(num_inputs)))
    builder.ExportInput(law.get_input_port(0), MEASUREMENT_PORT)
    builder.ExportInput(unused.get_input_port(0), INPUT_PORT)
    builder.ExportOutput(law.get_output_port(0), ESTIMATE_PORT)
    diagram = builder.Build()
    diagram.set_name("raw_measurement")
    return diagram


def _stateless_gain(D: PiecewisePolynomial) -> TrajectoryAffineSystem:
    return _stateless_affine(D, PiecewisePolynomial(np.zeros((D.rows(), 1))))


def _stateless_affine(D: PiecewisePolynomial, y0: PiecewisePolynomial) -> TrajectoryAffineSystem:
    """y = D(t) u + y0(t) with no state."""
    rows, cols = D.rows(), D.cols()

    def empty(r: int, c: int) -> PiecewisePolynomial:
        return PiecewisePolynomial(np.zeros((r, c)))

    return TrajectoryAffineSystem(empty(0, 0), empty(0, cols), empty(0, 1), empty(rows, 0),
                                  D, y0, 0.0)
