"""A numeric-route plant through the tracker design, closed loops, Monte-Carlo, disturbances
and animation: the same numbers as the symbolic route of the same model."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from diagrams.animation import MultibodyScene, ReplayTrack, record_animation, scene_for_plant
from diagrams.closed_loop import TrackingClosedLoopFactory
from diagrams.initial_states import samples_around_reference
from diagrams.monte_carlo import MonteCarloOptions, run_monte_carlo
from diagrams.tracking_judge import TrackingJudge
from diagrams.worst_case import WorstCaseOptions, search_worst_disturbance
from systems.lqr import TwoStageTrackerOptions, design_two_stage_tracker
from systems.plants import Plant
from systems.plants.models import model_path
from systems.trajopt import CollocationOptions, TrajectoryProblem, solve_trajectory
from tests.diagrams.animation.meshcat_pages import (
    ANGLE_TOLERANCE,
    TIMES,
    angle_about,
    frame_states,
    tracks,
)


@pytest.fixture(scope="module")
def routes():
    path = model_path("pendulum.urdf")
    symbolic = Plant.from_multibody(path, route="symbolic")
    numeric = Plant.from_multibody(path, route="numeric")
    problem = TrajectoryProblem(plant=numeric, num_segments=10, initial_state=np.zeros(2),
                                goal_state=np.array([np.pi, 0.0]), final_time=3.0,
                                final_input=np.zeros(1))
    reference = solve_trajectory(problem, CollocationOptions(derivatives="drake"))
    return symbolic, numeric, reference


@pytest.mark.slow
def test_tracker_and_saturated_monte_carlo_equal_the_symbolic_routes(routes):
    symbolic, numeric, reference = routes
    options = TwoStageTrackerOptions(Q=np.diag([10.0, 1.0]), R=np.array([[1.0]]))
    ours = design_two_stage_tracker(numeric, reference, options)
    theirs = design_two_stage_tracker(symbolic, reference, options, allow_identity_mismatch=True)
    np.testing.assert_allclose(ours.K_stage1, theirs.K_stage1, rtol=1e-9)
    for t in np.linspace(reference.t0, reference.t_f, 7):
        np.testing.assert_allclose(ours.K.value(t), theirs.K.value(t), rtol=1e-6, atol=1e-8)
    np.testing.assert_array_equal(ours.input_upper, [3.0])  # the URDF's effort limit
    samples = samples_around_reference(reference, [0.2, 0.2], 4, np.random.default_rng(0),
                                       reference.t_f + 1.0)
    judge = TrackingJudge.for_tracker(ours, 0.05)
    results = [run_monte_carlo(TrackingClosedLoopFactory(plant=plant, tracker=ours,
                                                         allow_identity_mismatch=other),
                               judge, samples, MonteCarloOptions(workers=1, chunk_size=4))
               for plant, other in ((numeric, False), (symbolic, True))]
    assert list(results[0].verdicts) == ["success"] * 4
    np.testing.assert_allclose(results[0].final_states, results[1].final_states, atol=1e-6)


@pytest.mark.slow
def test_the_worst_case_search_finds_the_symbolic_routes_worst_disturbance(routes):
    symbolic, numeric, reference = routes
    options = TwoStageTrackerOptions(Q=np.diag([10.0, 1.0]), R=np.array([[1.0]]))
    tracker = design_two_stage_tracker(numeric, reference, options)
    found = []
    for plant, other in ((numeric, False), (symbolic, True)):
        factory = TrackingClosedLoopFactory(plant=plant, tracker=tracker,
                                            allow_identity_mismatch=other)
        found.append(search_worst_disturbance(
            factory, [0.0, 0.5], 0.5, lambda record: float(abs(record.final_state[0] - np.pi)),
            reference.states[:, 0], 0.0, reference.t_f, np.random.default_rng(3),
            WorstCaseOptions(segments=3, refinements=0, random_starts=2, max_evaluations=10)))
    assert found[0].objective > found[0].zero_objective
    assert found[0].objective == pytest.approx(found[1].objective, rel=1e-6)
    np.testing.assert_array_equal(found[0].values, found[1].values)


def test_the_disturbed_system_adds_w_to_drakes_f(routes):
    symbolic, numeric, _ = routes
    finals = []
    for plant in (numeric, symbolic):
        builder = DiagramBuilder()
        system = builder.AddSystem(plant.disturbed_drake_system())
        u = builder.AddSystem(ConstantVectorSource([0.5]))
        w = builder.AddSystem(ConstantVectorSource([0.1, -0.3]))
        builder.Connect(u.get_output_port(0), system.GetInputPort("u"))
        builder.Connect(w.get_output_port(0), system.GetInputPort("w"))
        diagram = builder.Build()
        simulator = Simulator(diagram)
        simulator.get_mutable_integrator().set_target_accuracy(1e-10)
        simulator.get_mutable_context().SetContinuousState([0.3, 0.0])
        simulator.AdvanceTo(1.0)
        finals.append(simulator.get_context().get_continuous_state_vector().CopyToVector())
    np.testing.assert_allclose(finals[0], finals[1], atol=1e-8)


def test_the_animation_draws_the_models_own_links(tmp_path):
    plant = Plant.from_multibody(model_path("planar_arm4.urdf"))
    scene = scene_for_plant(plant)
    assert isinstance(scene, MultibodyScene) and scene.model.endswith("planar_arm4.urdf")
    states = np.zeros((8, TIMES.size))
    states[0], states[1] = 0.4 * TIMES, -0.3 * TIMES
    track = ReplayTrack(TIMES, states)
    result = record_animation(scene, [track], tmp_path / "arm.html", "planar arm")
    animated = tracks(result.path)
    _, link1 = animated["/drake/visualizer/planar_arm4/link1"][".quaternion"]
    times, link2 = animated["/drake/visualizer/planar_arm4/link2"][".quaternion"]
    expected = frame_states(track, times, result)
    np.testing.assert_allclose(angle_about(link1, 1), expected[0], atol=ANGLE_TOLERANCE)
    np.testing.assert_allclose(angle_about(link2, 1), expected[0] + expected[1],
                               atol=ANGLE_TOLERANCE)
