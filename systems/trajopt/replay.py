"""Open-loop replay of a Reference: simulate the plant under u_ref with a tight integrator.

The replay error says how far the NLP's discretized dynamics are from the
plant: ``final_error`` = |x(t_f) - goal|_2 and ``max_deviation`` =
max_t |x(t) - x_ref(t)|_2 over a sample grid (every knot plus
``samples_per_interval - 1`` points inside each knot interval).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource

from systems.plants.plant import Plant
from systems.trajopt.reference import Reference
from systems.validation import positive_integer, real

REPLAY_ACCURACY = 1e-10
"""Target accuracy of the error-controlled fifth-order Runge-Kutta integrator."""

REPLAY_SAMPLES_PER_INTERVAL = 8


@dataclass(frozen=True)
class ReplayResult:
    """The simulated states beside x_ref at the sample times, and the two error figures."""

    times: np.ndarray
    simulated_states: np.ndarray
    reference_states: np.ndarray
    final_error: float
    max_deviation: float


def _sample_times(knots: np.ndarray, per_interval: int) -> np.ndarray:
    fractions = np.arange(per_interval) / per_interval
    inner = (knots[:-1, None] + np.diff(knots)[:, None] * fractions[None, :]).reshape(-1)
    return np.append(inner, knots[-1])


def replay(
    reference: Reference, plant: Plant, accuracy: float = REPLAY_ACCURACY,
    samples_per_interval: int = REPLAY_SAMPLES_PER_INTERVAL,
) -> ReplayResult:
    """Simulate ``plant.drake_system()`` from x_ref(t0) under u_ref; compare with x_ref.

    Raises DimensionError or IdentityMismatchError if the reference was made for
    another plant (:meth:`Reference.check_plant`).

    A first-order-hold input comes from a TrajectorySource of
    ``reference.input_trajectory()``. A zero-order-hold input is applied as a
    fixed input value per knot interval instead: a Runge-Kutta step that ends
    on a knot evaluates a stage at the knot, where a held input has already
    jumped to the next value, which would blur the discontinuity.
    """
    reference.check_plant(plant)  # n, m, and the identity it was solved for (if recorded)
    accuracy = real(accuracy, "replay: accuracy", lower=0.0, lower_open=True, upper=1e-2,
                    upper_open=True)
    samples_per_interval = positive_integer(samples_per_interval,
                                            "replay: samples_per_interval")
    zoh = reference.input_interpolation == "zoh"
    builder = DiagramBuilder()
    system = builder.AddSystem(plant.drake_system())
    if not zoh:
        source = builder.AddSystem(TrajectorySource(reference.input_trajectory()))
        builder.Connect(source.get_output_port(0), system.get_input_port(0))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    step = float(np.min(np.diff(reference.times)))
    ApplySimulatorConfig(
        SimulatorConfig(integration_scheme="runge_kutta5", accuracy=accuracy,
                        max_step_size=step, use_error_control=True),
        simulator,
    )
    context = simulator.get_mutable_context()
    plant_context = diagram.GetMutableSubsystemContext(system, context)
    context.SetTime(reference.t0)
    context.SetContinuousState(reference.states[:, 0])
    input_port = system.get_input_port(0)
    if zoh:
        input_port.FixValue(plant_context, reference.inputs[:, 0])
    simulator.Initialize()
    times = _sample_times(reference.times, samples_per_interval)
    simulated = np.empty((plant.n, times.size))
    simulated[:, 0] = reference.states[:, 0]
    for i in range(1, times.size):
        simulator.AdvanceTo(times[i])
        simulated[:, i] = context.get_continuous_state_vector().CopyToVector()
        if zoh and i % samples_per_interval == 0 and i < times.size - 1:
            input_port.FixValue(plant_context, reference.inputs[:, i // samples_per_interval])
    expected = reference.x(times)
    final_error = float(np.linalg.norm(simulated[:, -1] - _goal(reference)))
    max_deviation = float(np.max(np.linalg.norm(simulated - expected, axis=0)))
    return ReplayResult(times, simulated, expected, final_error, max_deviation)


def _goal(reference: Reference) -> np.ndarray:
    return reference.goal if reference.goal.size == reference.num_states else reference.x_final


def with_replay(reference: Reference, plant: Plant) -> Reference:
    """The reference with ``replay_final_error`` and ``replay_max_deviation`` filled in."""
    result = replay(reference, plant)
    return reference.with_diagnostics(
        replay_final_error=result.final_error, replay_max_deviation=result.max_deviation
    )
