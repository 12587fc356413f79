"""Closed-loop diagrams: a dynamically exact reference is followed to integration accuracy."""

import numpy as np
import pytest
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from diagrams.closed_loop import TrackingClosedLoopFactory, build_tracking_closed_loop
from diagrams.disturbance import BoundedDisturbance
from diagrams.monte_carlo.records import TRACKING_ERROR_SIGNAL
from systems.errors import (
    DimensionError,
    IdentityMismatchError,
    ParameterError,
    ParameterTypeError,
)
from systems.lqr.stage1 import design_stage1
from systems.lqr.tracker import TwoStageTracker, TwoStageTrackerOptions, design_two_stage_tracker
from systems.plants import Nonlinear3D, Pendulum, PendulumParameters
from systems.trajopt.reference import Reference

Q = np.diag([10.0, 1.0])
R = np.array([[20.0]])
TIGHT = SimulatorConfig(integration_scheme="runge_kutta5", accuracy=1e-10, max_step_size=0.01)
FOLLOW_TOLERANCE = 1e-6  # |x - x_ref| of the tight closed loop started on x_ref(0)
REFERENCE_KNOTS = 201


def _exact_reference(plant: Pendulum) -> Reference:
    """A reference that solves the plant exactly: u_ref first-order hold, x_ref by a tight
    simulation, x_ref' = f(x_ref, u_ref) at the knots (cubic Hermite error ~ h^4 ~ 1e-12)."""
    stage1 = design_stage1(plant, [np.pi, 0.0], [0.0], Q, R)
    times = np.linspace(0.0, 1.0, REFERENCE_KNOTS)
    start = np.array([np.pi - 0.4, 0.5])
    # inputs: the stage-1 law along its own (linearized) closed loop, a smooth profile
    closed = stage1.A - stage1.B @ stage1.K
    inputs = np.array([stage1.control(stage1.x_f + _expm(closed * t) @ (start - stage1.x_f))
                       for t in times]).T
    builder = DiagramBuilder()
    system = builder.AddSystem(plant.drake_system())
    source = builder.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(times,
                                                                                   inputs)))
    builder.Connect(source.get_output_port(0), system.get_input_port(0))
    simulator = Simulator(builder.Build())
    ApplySimulatorConfig(TIGHT, simulator)
    context = system.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    context.SetContinuousState(start)
    states = [start]
    for t in times[1:]:
        simulator.AdvanceTo(t)
        states.append(context.get_continuous_state_vector().CopyToVector())
    states = np.array(states).T
    derivatives = np.column_stack([plant.f(states[:, k], inputs[:, k])
                                   for k in range(times.size)])
    return Reference(times, states, derivatives, inputs, input_interpolation="foh",
                     goal=np.array([np.pi, 0.0]))


def _expm(matrix: np.ndarray) -> np.ndarray:
    values, vectors = np.linalg.eig(matrix)
    return (vectors @ np.diag(np.exp(values)) @ np.linalg.inv(vectors)).real


def _simulate(loop, x0, t_end, config=TIGHT):
    simulator = Simulator(loop.diagram)
    ApplySimulatorConfig(config, simulator)
    context = simulator.get_mutable_context()
    loop.set_state(context, x0)
    simulator.Initialize()
    simulator.AdvanceTo(t_end)
    return simulator, context


@pytest.fixture(scope="module")
def pendulum():
    return Pendulum()


@pytest.fixture(scope="module")
def exact_tracker(pendulum):
    reference = _exact_reference(pendulum)
    options = TwoStageTrackerOptions(Q=Q, R=R, goal_input=[0.0])
    return reference, design_two_stage_tracker(pendulum, reference, options)


def test_closed_loop_from_x_ref_0_follows_the_reference(pendulum, exact_tracker):
    reference, tracker = exact_tracker
    loop = build_tracking_closed_loop(pendulum, tracker)
    _, context = _simulate(loop, reference.x(0.0), reference.t_f)
    log = loop.state_logger.FindLog(context)
    deviation = log.data() - reference.x(log.sample_times())
    assert log.num_samples() > 10
    assert np.max(np.abs(deviation)) < FOLLOW_TOLERANCE
    errors = loop.extra_loggers[TRACKING_ERROR_SIGNAL].FindLog(context)
    before_t_f = errors.sample_times() < reference.t_f  # from t_f on, the error is x - x_f
    assert np.max(np.abs(errors.data()[:, before_t_f])) < FOLLOW_TOLERANCE


def test_closed_loop_from_a_perturbed_start_converges_to_the_goal(pendulum, exact_tracker):
    reference, tracker = exact_tracker
    loop = build_tracking_closed_loop(pendulum, tracker)
    _, context = _simulate(loop, reference.x(0.0) + [0.2, -0.3], reference.t_f + 4.0)
    assert np.linalg.norm(loop.get_state(context) - tracker.x_f) < 1e-3


def test_the_tracker_saturates_at_the_plants_box_by_default(pendulum, exact_tracker):
    reference, tracker = exact_tracker
    assert tracker.saturate and TwoStageTrackerOptions(Q=Q, R=R).saturate
    loop = build_tracking_closed_loop(pendulum, tracker)
    assert loop.saturation is not None
    _, context = _simulate(loop, reference.x(0.0) + [1.0, 2.0], reference.t_f + 1.0)
    inputs = loop.input_logger.FindLog(context).data()
    assert np.max(np.abs(inputs)) == pytest.approx(5.0)
    free = build_tracking_closed_loop(pendulum, tracker.with_saturation(False))
    assert free.saturation is None
    _, context = _simulate(free, reference.x(0.0) + [1.0, 2.0], reference.t_f + 1.0)
    assert np.max(np.abs(free.input_logger.FindLog(context).data())) > 5.0


def test_disturbance_source_is_seeded_and_bounded(pendulum, exact_tracker):
    from pydrake.common import RandomGenerator

    reference, tracker = exact_tracker
    disturbance = BoundedDisturbance(bound=[0.0, 0.5], hold_interval=0.05)
    finals = []
    for seed in (1, 1, 2):
        loop = build_tracking_closed_loop(pendulum, tracker, disturbance)
        assert loop.has_random_sources and loop.disturbance is not None
        simulator = Simulator(loop.diagram)
        ApplySimulatorConfig(TIGHT, simulator)
        context = simulator.get_mutable_context()
        loop.diagram.SetRandomContext(context, RandomGenerator(seed))
        loop.set_state(context, reference.x(0.0))
        simulator.Initialize()
        simulator.AdvanceTo(reference.t_f)
        w = loop.disturbance.get_output_port(0).Eval(
            loop.disturbance.GetMyContextFromRoot(context))
        assert w[0] == 0.0 and abs(w[1]) <= 0.5
        finals.append(loop.get_state(context))
    np.testing.assert_array_equal(finals[0], finals[1])
    assert not np.array_equal(finals[0], finals[2])
    assert np.linalg.norm(finals[0] - reference.x_final) > FOLLOW_TOLERANCE


def test_tracker_of_another_plant_is_rejected(exact_tracker):
    _, tracker = exact_tracker
    with pytest.raises(DimensionError, match="design the tracker for this plant"):
        build_tracking_closed_loop(Nonlinear3D(), tracker)


def test_a_tracker_of_another_pendulum_is_refused_unless_allowed(exact_tracker, tmp_path):
    _, tracker = exact_tracker
    heavy = Pendulum(PendulumParameters(mass=2.0))
    for candidate in (tracker, TwoStageTracker.load(tracker.save(tmp_path / "tracker"))):
        with pytest.raises(IdentityMismatchError, match="dynamics_sha256") as info:
            build_tracking_closed_loop(heavy, candidate)
        assert info.value.differences == ("dynamics_sha256",)
        with pytest.raises(IdentityMismatchError):
            TrackingClosedLoopFactory(plant=heavy, tracker=candidate)
    allowed = TrackingClosedLoopFactory(plant=heavy, tracker=tracker, allow_identity_mismatch=True)
    assert allowed.build().diagram is not None
    narrow = Pendulum(input_limit=0.1)  # same dynamics, another input box
    with pytest.raises(IdentityMismatchError, match="input_lower"):
        build_tracking_closed_loop(narrow, tracker)


def test_bad_closed_loop_arguments_raise_typed_errors(pendulum, exact_tracker):
    from diagrams.closed_loop import assemble_closed_loop

    _, tracker = exact_tracker
    with pytest.raises(ParameterTypeError, match="assemble_closed_loop plant"):
        assemble_closed_loop("pendulum", tracker.controller_system())
    with pytest.raises(ParameterTypeError, match="assemble_closed_loop controller"):
        assemble_closed_loop(pendulum, tracker)
    with pytest.raises(ParameterError, match="no output port 'status'"):
        assemble_closed_loop(pendulum, tracker.controller_system(),
                             logged_controller_outputs=("status",))
    loop = build_tracking_closed_loop(pendulum, tracker)
    context = loop.diagram.CreateDefaultContext()
    with pytest.raises(ParameterError, match="not finite"):
        loop.set_state(context, [np.nan, 0.0])


def test_bad_disturbance_parameters_raise():
    with pytest.raises(ParameterError, match="bound"):
        BoundedDisturbance(bound=[-1.0, 0.0], hold_interval=0.1)
    with pytest.raises(ParameterError, match="hold_interval"):
        BoundedDisturbance(bound=[1.0, 0.0], hold_interval=0.0)
    with pytest.raises(ParameterError, match="BoundedDisturbance.bound must not contain NaN"):
        BoundedDisturbance(bound=[np.nan, 0.0], hold_interval=0.1)
    with pytest.raises(ParameterError, match="bound must not contain NaN or inf"):
        BoundedDisturbance(bound=[np.inf, 0.0], hold_interval=0.1)
    with pytest.raises(ParameterError, match="hold_interval"):
        BoundedDisturbance(bound=[1.0, 0.0], hold_interval=np.inf)
    with pytest.raises(ParameterTypeError, match="hold_interval"):
        BoundedDisturbance(bound=[1.0, 0.0], hold_interval="0.1")
    with pytest.raises(ParameterTypeError, match="BoundedDisturbance.kind"):
        BoundedDisturbance(bound=[1.0, 0.0], hold_interval=0.1, kind=None)
