"""What an animation draws: a plant's geometry, a body over obstacles, or a point in state space.

Each scene follows :class:`~diagrams.animation.recording.Scene`: ``record(meshcat, frames)``
draws its static objects, starts Meshcat's recording and records every frame.

- :class:`MultibodyScene`: the visual geometry of an SDF/URDF model through
  MultibodyPlant + SceneGraph + MeshcatVisualizer, its positions q set from
  the first nq entries of each state (the (q, v) state of
  ``Plant.from_multibody``; ``AcrobotPlant``'s state is the same). Several
  tracks are copies of the model placed ``copy_offset`` apart.
  :func:`pendulum_scene` (the paper's pendulum, arm length l, theta = 0
  hanging down), :func:`cart_pole_scene` and :func:`acrobot_scene` (the
  models that ship with Drake) are the common ones.
- :class:`~diagrams.animation.bodies.PlanarVehicleScene`: a box with a nose
  at (x, y) heading psi over the floor, obstacles, the target, a tube's cells
  and the reference (unicycle, SCOTS vehicle).
- :class:`~diagrams.animation.bodies.StateSpaceScene`: a ball moving in two
  or three state coordinates, each scaled to [-1, 1] (plants without
  geometry, e.g. the 3-state system).

:func:`scene_for_plant` picks one for the toolkit's plants.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from diagrams.animation.bodies import PlanarVehicleScene, StateSpaceScene
from diagrams.animation.recording import Frames
from systems.errors import DimensionError, ParameterError
from systems.plants import Pendulum, Unicycle
from systems.plants.scots_vehicle import ScotsVehicle
from systems.validation import finite_array, one_of, positive_real

CART_POLE_SDF = "package://drake/examples/multibody/cart_pole/cart_pole.sdf"
ACROBOT_URDF = "package://drake/examples/acrobot/Acrobot.urdf"
MODEL_FORMATS = ("urdf", "sdf")
REFERENCE_POINTS = 200
"""Points of a reference's line in a scene."""
def _place_camera(meshcat, position, target) -> None:
    meshcat.SetCameraPose(np.asarray(position, float), np.asarray(target, float))


@dataclass(frozen=True)
class MultibodyScene:
    """A model's visual geometry, posed from each state's first nq entries.

    Attributes
    ----------
    model : str
        A model file path or a ``package://`` URL (or empty, with ``model_text``).
    model_text : str
        The model itself, in ``model_format`` ("urdf" or "sdf").
    copy_offset : (3,) floats
        Copy k of the model (track k) stands at k * copy_offset [m].
    camera_position, camera_target : (3,) floats
        The view of one copy [m]; several copies are seen from further back.
    description : str
    floating_base : str
        "quaternion" (Drake's default joint of a free body) or "rpy" (a roll-pitch-yaw
        floating joint, as ``Plant.from_multibody`` loads free bodies), so that q matches.
    """

    model: str = ""
    model_text: str = ""
    model_format: str = "urdf"
    copy_offset: tuple[float, float, float] = (0.0, 0.0, 1.5)
    camera_position: tuple[float, float, float] = (0.0, -4.0, 1.0)
    camera_target: tuple[float, float, float] = (0.0, 0.0, 0.0)
    description: str = ""
    floating_base: str = "quaternion"

    def __post_init__(self):
        if bool(self.model) == bool(self.model_text):
            raise ParameterError("MultibodyScene: give exactly one of model (a file or "
                                 "package:// URL) and model_text")
        one_of(self.model_format, "MultibodyScene.model_format", MODEL_FORMATS)
        one_of(self.floating_base, "MultibodyScene.floating_base", ("quaternion", "rpy"))
        for name in ("copy_offset", "camera_position", "camera_target"):
            finite_array(getattr(self, name), f"MultibodyScene.{name}", shape=(3,))

    def record(self, meshcat, frames: Frames) -> tuple[str, ...]:
        from pydrake.math import RigidTransform

        diagram, plant, instances, visualizer = self._replay_diagram(
            meshcat, len(frames.states), frames.frames_per_second)
        nq = plant.num_positions(instances[0])
        if frames.states[0].shape[0] < nq:
            raise DimensionError(f"MultibodyScene {self._label()}: states of size "
                                 f"{frames.states[0].shape[0]} cannot set its {nq} positions")
        context = diagram.CreateDefaultContext()
        visualizer_context = visualizer.GetMyContextFromRoot(context)
        offsets = [k * np.asarray(self.copy_offset, float) for k in range(len(instances))]
        centre = np.mean(offsets, axis=0)
        back = 1.0 + 0.5 * (len(instances) - 1)
        target = np.asarray(self.camera_target, float)
        _place_camera(meshcat, centre + target + back * (np.asarray(self.camera_position) - target),
                      centre + target)
        meshcat.SetProperty("/Grid", "visible", True)
        q = np.zeros(plant.num_positions())
        visualizer.StartRecording(False)
        for f in range(frames.count):
            for instance, states in zip(instances, frames.states, strict=True):
                plant.SetPositionsInArray(instance, states[:nq, f], q)
            context.SetTime(float(frames.recording_times[f]))
            diagram.get_input_port(0).FixValue(context, q)
            visualizer.ForcedPublish(visualizer_context)
            if f == 0:  # the copies' frames exist now: move each to its place
                for instance, offset in zip(instances, offsets, strict=True):
                    meshcat.SetTransform(
                        f"/drake/visualizer/{plant.GetModelInstanceName(instance)}",
                        RigidTransform(offset))
        visualizer.StopRecording()
        if len(instances) == 1:
            return (frames.labels[0],)
        return tuple(f"{label}: the copy at {np.round(offset, 3).tolist()} m"
                     for label, offset in zip(frames.labels, offsets, strict=True))

    def _label(self) -> str:
        return self.model or f"({self.model_format} text)"

    def _replay_diagram(self, meshcat, copies: int, frames_per_second: float):
        """Copies of the model in one MultibodyPlant, q as the diagram's input, a visualizer."""
        from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams, Role, SceneGraph
        from pydrake.multibody.parsing import Parser
        from pydrake.multibody.plant import BaseBodyJointType, MultibodyPlant
        from pydrake.systems.framework import DiagramBuilder
        from pydrake.systems.primitives import PassThrough
        from pydrake.systems.rendering import MultibodyPositionToGeometryPose

        builder = DiagramBuilder()
        scene_graph = builder.AddSystem(SceneGraph())
        plant = MultibodyPlant(0.0)
        plant.RegisterAsSourceForSceneGraph(scene_graph)
        if self.floating_base == "rpy":
            plant.SetBaseBodyJointType(BaseBodyJointType.kRpyFloatingJoint)
        parser = Parser(plant)
        parser.SetAutoRenaming(True)
        instances = []
        try:
            for _ in range(copies):
                if self.model_text:
                    added = parser.AddModelsFromString(self.model_text, self.model_format)
                elif "://" in self.model:
                    added = parser.AddModelsFromUrl(self.model)
                else:
                    added = parser.AddModels(self.model)
                instances.append(added[0])
        except RuntimeError as error:
            raise ParameterError(f"MultibodyScene: Drake could not parse {self._label()}: "
                                 f"{error}") from None
        plant.Finalize()
        to_pose = builder.AddSystem(MultibodyPositionToGeometryPose(plant))
        builder.Connect(to_pose.get_output_port(),
                        scene_graph.get_source_pose_port(plant.get_source_id()))
        positions = builder.AddSystem(PassThrough(plant.num_positions()))
        builder.Connect(positions.get_output_port(), to_pose.get_input_port())
        builder.ExportInput(positions.get_input_port(), "positions")
        params = MeshcatVisualizerParams()
        params.role = Role.kIllustration
        params.publish_period = 1.0 / frames_per_second  # the recording's frame rate
        visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, params)
        return builder.Build(), plant, instances, visualizer


PENDULUM_URDF = """<?xml version="1.0"?>
<robot name="pendulum">
  <link name="pivot">
    <visual><geometry><sphere radius="{pivot}"/></geometry>
      <material name="grey"><color rgba="0.4 0.4 0.4 1"/></material></visual>
  </link>
  <joint name="pivot_weld" type="fixed">
    <parent link="world"/><child link="pivot"/><origin xyz="0 0 {height}"/>
  </joint>
  <link name="arm">
    <inertial><origin xyz="0 0 -{length}"/><mass value="1"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual><origin xyz="0 0 -{half}"/><geometry><cylinder length="{length}" radius="{rod}"/>
      </geometry><material name="red"><color rgba="0.85 0.15 0.1 1"/></material></visual>
    <visual><origin xyz="0 0 -{length}"/><geometry><sphere radius="{bob}"/></geometry>
      <material name="blue"><color rgba="0.1 0.3 0.8 1"/></material></visual>
  </link>
  <joint name="theta" type="continuous">
    <parent link="pivot"/><child link="arm"/><axis xyz="0 1 0"/>
  </joint>
</robot>
"""
"""A point mass on a massless rod, theta = 0 hanging down, rotating about the y axis."""


def pendulum_scene(length: float = 0.5) -> MultibodyScene:
    """The pendulum of eq. (2.3.1) with arm length ``length`` [m] (Table 2.1: 0.5 m)."""
    length = positive_real(length, "pendulum_scene.length")
    text = PENDULUM_URDF.format(length=length, half=length / 2, height=1.3 * length,
                                pivot=0.05 * length, rod=0.02 * length, bob=0.1 * length)
    return MultibodyScene(model_text=text, copy_offset=(2.6 * length, 0.0, 0.0),
                          camera_position=(0.0, -5.0 * length, 1.3 * length),
                          camera_target=(0.0, 0.0, 1.3 * length),
                          description=f"pendulum, arm {length:g} m, theta = 0 hanging down")


def cart_pole_scene() -> MultibodyScene:
    """Drake's ``cart_pole.sdf`` (pole 0.5 m, theta = 0 hanging down); copies stacked in z."""
    return MultibodyScene(CART_POLE_SDF, copy_offset=(0.0, 0.0, 1.4),
                          camera_position=(0.0, -4.0, 0.5),
                          description="cart-pole of cart_pole.sdf (state p, theta, ...)")


def acrobot_scene() -> MultibodyScene:
    """Drake's ``Acrobot.urdf`` (links 1 m and 2 m, hanging down at (0, 0))."""
    return MultibodyScene(ACROBOT_URDF, copy_offset=(6.5, 0.0, 0.0),
                          camera_position=(0.0, -10.0, 0.0),
                          description="acrobot of Acrobot.urdf (state theta1, theta2, ...)")


def scene_for_plant(plant, tube=None, reference=None):
    """The scene of one of the toolkit's plants.

    - ``Pendulum``: :func:`pendulum_scene` with the plant's arm length;
    - ``ScotsVehicle``: ``PlanarVehicleScene.for_scots_vehicle()``;
    - ``Unicycle``: ``PlanarVehicleScene.for_tube(tube)`` (or over ``reference``);
    - the cart-pole (``systems.plants.cart_pole.cartpole``, or ``cart_pole.sdf`` through
      ``Plant.from_multibody``, recognised by its state names): :func:`cart_pole_scene`;
    - the acrobot of ``Acrobot.urdf``: :func:`acrobot_scene`;
    - a numeric-route plant of a model file (``Plant.from_multibody``): a
      :class:`MultibodyScene` of that model's own geometry;
    - any other plant: a :class:`StateSpaceScene` of its first three states
      (two for n = 2) with the tube's cells and the reference.

    Parameters
    ----------
    plant : Plant
    tube : Tube, optional
        Drawn where the scene can (vehicles, state space).
    reference : Reference, optional
        Drawn as a line at its knots (when no tube gives one).
    """
    names = tuple(plant.state_names)
    if isinstance(plant, Pendulum):
        return pendulum_scene(plant.parameters.length)
    if isinstance(plant, ScotsVehicle):
        return PlanarVehicleScene.for_scots_vehicle()
    if plant.name == "cartpole" or names[:2] == ("CartSlider_x", "PolePin_q"):
        return cart_pole_scene()
    if names[:2] == ("shoulder_q", "elbow_q"):
        return acrobot_scene()
    field = plant.numeric_field
    if field is not None and field.source is not None:
        source = field.source
        return MultibodyScene(model=source.model, model_text=source.text,
                              model_format=source.text_format,
                              floating_base="rpy" if source.floating_base == "rpy"
                              else "quaternion",
                              description=f"{plant.name}: the model's own geometry")
    states = None if reference is None else reference.x(
        np.linspace(reference.t0, reference.t_f, REFERENCE_POINTS))
    if isinstance(plant, Unicycle):
        if tube is not None:
            return PlanarVehicleScene.for_tube(tube)
        return PlanarVehicleScene(reference=states, description="unicycle over its reference")
    region = None if tube is None else tube.grid.centers(np.flatnonzero(tube.domain))
    if tube is not None:
        states = tube.node_states.T
    return StateSpaceScene(names, tuple(range(min(3, plant.n))), reference=states,
                           region_points=region,
                           description=f"{plant.name} in state space")
