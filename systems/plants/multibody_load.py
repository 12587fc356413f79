r"""A MultibodyPlant model loaded for a plant: parsed continuous, floating bases in roll-pitch-yaw,
and every element the toolkit cannot use refused by name.

:class:`MultibodySource` says where a model comes from (a file path, a ``package://`` URL,
or model text in URDF or SDFormat) and :func:`build_multibody` parses it into a new
``MultibodyPlant`` (time step 0: continuous, whatever the user's own plant used) registered
with a ``SceneGraph`` in one Diagram whose input port 0 ``"u"`` is the actuation and whose
output port 0 ``"x"`` is the state (q, v). That Diagram is the Drake system of a plant on
the numeric route (:mod:`systems.plants.multibody_field`), with the model's own geometry.

Floating bases. A free body gets Drake's quaternion floating joint by default (nq = 7,
nv = 6): the state (q, v) has 13 entries bound by |quaternion| = 1, so a linearization has
a direction the dynamics never leave and LQR on it is degenerate (not stabilizable). On
load from a file the base joint becomes Drake's ``RpyFloatingJoint`` (``floating_base=
"rpy"``, the default): q = (roll, pitch, yaw, x, y, z), v = (angular velocity in the world
frame, translational velocity), nq = nv = 6, and

.. math::

    \dot{q}_{rpy} = N(r, p)\,\omega, \qquad N \text{ singular at pitch } p = \pm\pi/2,

so the plant is valid for |pitch| < pi/2 only (keep the state box inside it). With
``floating_base="refuse"`` such a model is refused instead, naming the bodies and this fix.

:func:`check_multibody_elements` refuses, with a :class:`~systems.errors.ModelElementError`
naming the element and the fix: a discrete MultibodyPlant object (time step > 0), a
quaternion floating base on a MultibodyPlant object (it cannot be re-parsed), a ball joint
(Drake's ``ball_rpy``: unactuated rotations in angles singular at pitch +-pi/2), any other
joint with nq != nv, a model without actuators, and collision geometry on moving
bodies with nothing welded to the world to collide with (a forgotten ground).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

from pydrake.geometry import Role, SceneGraph
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlantSceneGraph,
    BaseBodyJointType,
    MultibodyPlant,
)
from pydrake.systems.framework import Diagram, DiagramBuilder

from systems.errors import ModelElementError, PlantConversionError
from systems.validation import one_of

_log = logging.getLogger(__name__)

FLOATING_BASES = ("rpy", "refuse")
"""What loading does with a free body: a roll-pitch-yaw floating joint, or refuse."""

MODEL_FORMATS = ("urdf", "sdf")


@dataclass(frozen=True)
class MultibodySource:
    """Where a model comes from, and how to load it (plain data: it pickles).

    Attributes
    ----------
    model : str
        A file path or a ``package://`` URL ("" when ``text`` holds the model).
    text : str
        The model itself, in ``text_format``.
    text_format : str
        "urdf" or "sdf".
    floating_base : str
        "rpy" (replace a quaternion floating base by an ``RpyFloatingJoint``) or "refuse".
    """

    model: str = ""
    text: str = ""
    text_format: str = "urdf"
    floating_base: str = "rpy"

    def __post_init__(self):
        one_of(self.floating_base, "from_multibody floating_base", FLOATING_BASES)
        one_of(self.text_format, "from_multibody text_format", MODEL_FORMATS)
        if bool(self.model) == bool(self.text):
            raise PlantConversionError("MultibodySource: give exactly one of model (a path or "
                                       "URL) and text (the model itself)", self.model)

    @property
    def label(self) -> str:
        """The model's name in messages: its path or URL, or "(urdf text)"."""
        return self.model or f"({self.text_format} text)"


@dataclass
class LoadedMultibody:
    """A model in its Diagram: the plant, its SceneGraph, and the Diagram (ports "u", "x")."""

    diagram: Diagram
    plant: MultibodyPlant
    scene_graph: SceneGraph


def _parse(parser: Parser, source: MultibodySource) -> None:
    label = source.label
    if source.text:
        parser.AddModelsFromString(source.text, source.text_format)
    elif "://" in source.model:
        parser.AddModelsFromUrl(source.model)
    else:
        if not Path(source.model).is_file():
            raise ModelElementError(f"from_multibody: no model file at {label!r}; pass an "
                                    "existing .urdf/.sdf path or a package:// URL", label,
                                    element=label)
        parser.AddModels(source.model)


def parse_error(error: Exception, label: str) -> ModelElementError:
    """Drake's parse failure as a typed error naming the URL or the file, and the fix."""
    text = str(error).strip()
    first = text.splitlines()[0] if text else type(error).__name__
    if "unknown package" in text.lower():
        return ModelElementError(
            f"from_multibody {label}: a package:// URL does not resolve ({first}); register "
            "the package directory (a package.xml beside the model, or parse it yourself "
            "with Parser.package_map().Add(name, path) and pass the finalized plant)",
            label, element=first)
    return ModelElementError(
        f"from_multibody: Drake could not parse {label} ({first}); fix the file so that it "
        "is valid URDF or SDFormat (Drake's message names the element)", label, element=label)


def build_multibody(source: MultibodySource) -> LoadedMultibody:
    """Parse ``source`` into a continuous MultibodyPlant + SceneGraph Diagram (module doc)."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    if source.floating_base == "rpy":
        plant.SetBaseBodyJointType(BaseBodyJointType.kRpyFloatingJoint)
    parser = Parser(plant)
    try:
        _parse(parser, source)
    except (RuntimeError, SystemExit) as error:  # Drake reports some errors as SystemExit
        raise parse_error(error, source.label) from None
    plant.Finalize()
    if source.floating_base == "rpy" and len(plant.GetFloatingBaseBodies()):
        _log.info("%s: floating base bodies as roll-pitch-yaw joints (singular at pitch "
                  "+-pi/2)", source.label)
    check_multibody_elements(plant, scene_graph, source.label)
    builder.ExportInput(plant.get_actuation_input_port(), "u")
    builder.ExportOutput(plant.get_state_output_port(), "x")
    diagram = builder.Build()
    return LoadedMultibody(diagram, plant, scene_graph)


def check_multibody_elements(plant: MultibodyPlant, scene_graph: SceneGraph | None,
                             label: str) -> None:
    """Refuse the elements of the module docstring, naming each and its fix."""
    if plant.time_step() != 0.0:
        raise ModelElementError(
            f"{label}: a discrete MultibodyPlant (time_step = {plant.time_step()}); pass the "
            "model file instead (it is parsed continuous) or build the plant with "
            "MultibodyPlant(time_step=0.0)", label, element="time_step")
    floating = sorted(plant.get_body(b).name() for b in plant.GetFloatingBaseBodies()
                      if _quaternion(plant, b))
    if floating:
        raise ModelElementError(
            f"{label}: floating base bodies {floating} have quaternion floating joints (nq = "
            "7, nv = 6: a linearization that cannot be stabilized); pass the model file "
            "(loaded with roll-pitch-yaw joints), or call plant.SetBaseBodyJointType("
            "BaseBodyJointType.kRpyFloatingJoint) before Finalize()", label,
            element=floating[0])
    for index in plant.GetJointIndices():
        joint = plant.get_joint(index)
        if "ball" in joint.type_name():
            raise ModelElementError(
                f"{label}: joint {joint.name()!r} is a ball joint ({joint.type_name()}: three "
                "rotations no URDF/SDF actuator drives, in roll-pitch-yaw angles singular at "
                "pitch +-pi/2); replace it by revolute joints (three about x, y, z, with "
                "light links between) and actuate those you need", label, element=joint.name())
        if joint.num_positions() != joint.num_velocities():
            raise ModelElementError(
                f"{label}: joint {joint.name()!r} ({joint.type_name()}) has nq = "
                f"{joint.num_positions()} != nv = {joint.num_velocities()}; replace it by "
                "revolute joints (e.g. a ball joint by three revolute joints about x, y, z)",
                label, element=joint.name())
    if plant.num_actuators() == 0:
        raise ModelElementError(
            f"{label}: the model has no actuators, so the plant would have no input; add one "
            "(URDF: a <transmission> with an <actuator>; SDF: a joint with an effort limit "
            "other than 0)", label, element="actuators")
    if scene_graph is not None:
        _check_ground(plant, scene_graph, label)


def _quaternion(plant: MultibodyPlant, body_index) -> bool:
    return plant.get_body(body_index).has_quaternion_dofs()


def _check_ground(plant: MultibodyPlant, scene_graph: SceneGraph, label: str) -> None:
    inspector = scene_graph.model_inspector()
    fixed = {b.index() for b in plant.GetBodiesWeldedTo(plant.world_body())}
    moving, ground = [], False
    for geometry in inspector.GetAllGeometryIds(Role.kProximity):
        body = plant.GetBodyFromFrameId(inspector.GetFrameId(geometry))
        if body is None or body.index() in fixed:
            ground = True
        else:
            moving.append(body.name())
    if moving and not ground:
        raise ModelElementError(
            f"{label}: bodies {sorted(set(moving))} have collision geometry but nothing "
            "welded to the world has any, so contact has no ground; add a ground (a link "
            "welded to 'world' with a <collision>) or remove the <collision> elements",
            label, element=sorted(set(moving))[0])
