r"""A quadrotor from its model file (``models/quadrotor.urdf``): the rotors a URDF cannot hold.

A URDF has no propellers: the shipped quadrotor is one floating rigid body with four rotor
frames welded to it. The rotors are added here as :class:`Thruster` data: rotor i pushes
with the force k_F u_i along the body z axis at its frame's position p_i and turns the body
with the reaction moment s_i k_M u_i about that axis (s_i = +1, -1, +1, -1: rotors 1, 3
spin one way, 2, 4 the other, as Drake's ``QuadrotorPlant``), u_i >= 0 the rotor command
(N for k_F = 1). Two Drake forms of the same machine come from the file:

- :func:`quadrotor_multibody`: the MultibodyPlant (roll-pitch-yaw floating base, time
  step 0) with Drake's ``Propeller`` in one Diagram, input "u" (4 commands), output "x"
  (q = (roll, pitch, yaw, x, y, z), v = (angular velocity in the world frame, velocity));
  what Drake's own DirectCollocation and the implicit transcription take;
- :func:`quadrotor_from_model`: ``QuadrotorPlant(m, L, I, k_F, k_M)`` with the mass,
  inertia and arm length read from the file, as a symbolic Plant (x, y, z, roll, pitch,
  yaw and their rates), for the tracker, Monte-Carlo and the study.

The two agree (``tests/plants/test_rotorcraft.py``): the rigid-body equations
:math:`m \ddot p = R(\mathrm{rpy}) (0, 0, \textstyle\sum_i k_F u_i) - m g e_z`,
:math:`I \dot\omega_B = \tau_B - \omega_B \times I \omega_B`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.examples import QuadrotorPlant
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlantSceneGraph,
    BaseBodyJointType,
    Propeller,
    PropellerInfo,
)
from pydrake.symbolic import Expression, MakeVectorVariable
from pydrake.systems.framework import DiagramBuilder

from systems.box import Box
from systems.errors import ModelElementError
from systems.plants.arguments import limit
from systems.plants.models import model_path
from systems.plants.plant import Plant
from systems.plants.quadrotor import STATE_NAMES

QUADROTOR_MODEL = "quadrotor.urdf"
BASE_BODY = "base_link"
ROTOR_FRAMES = ("rotor1", "rotor2", "rotor3", "rotor4")
THRUST_RATIO = 1.0
"""k_F, N per unit command (Drake's QuadrotorPlant default)."""
MOMENT_RATIO = 0.0245
"""k_M, N m per unit command (Drake's QuadrotorPlant default)."""
SPIN = (1.0, -1.0, 1.0, -1.0)


@dataclass(frozen=True)
class Thruster:
    """A force u_j * thrust_ratio along ``axis`` at ``position`` of body ``body`` (both in the
    body's frame, m), with the reaction moment u_j * moment_ratio about the axis (N m per
    input unit; its sign is the rotor's spin)."""

    body: str
    position: tuple[float, float, float]
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    thrust_ratio: float = 1.0
    moment_ratio: float = 0.0


def _parse(builder: DiagramBuilder, path: Path):
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    plant.SetBaseBodyJointType(BaseBodyJointType.kRpyFloatingJoint)
    Parser(plant).AddModels(str(path))
    plant.Finalize()
    for name in (BASE_BODY, *ROTOR_FRAMES):
        if not plant.HasBodyNamed(name):
            raise ModelElementError(f"{path}: the quadrotor model needs a link {name!r} (the "
                                    f"base and the rotor frames {ROTOR_FRAMES})", str(path),
                                    element=name)
    return plant, scene_graph


def quadrotor_thrusters(plant) -> tuple[Thruster, ...]:
    """The four rotors of a parsed quadrotor model as Thrusters on its base body."""
    context = plant.CreateDefaultContext()
    base = plant.GetBodyByName(BASE_BODY)
    thrusters = []
    for name, spin in zip(ROTOR_FRAMES, SPIN, strict=True):
        X_BR = plant.CalcRelativeTransform(context, base.body_frame(),
                                           plant.GetBodyByName(name).body_frame())
        thrusters.append(Thruster(BASE_BODY, tuple(float(c) for c in X_BR.translation()),
                                  (0.0, 0.0, 1.0), THRUST_RATIO, spin * MOMENT_RATIO))
    return tuple(thrusters)


def quadrotor_multibody(path: Path | str | None = None):
    """(diagram, plant, scene_graph, thrusters) of the model file (module docstring)."""
    path = model_path(QUADROTOR_MODEL) if path is None else Path(path)
    builder = DiagramBuilder()
    plant, scene_graph = _parse(builder, path)
    thrusters = quadrotor_thrusters(plant)
    base = plant.GetBodyByName(BASE_BODY).index()
    info = [PropellerInfo(base, RigidTransform(np.array(t.position)), t.thrust_ratio,
                          t.moment_ratio) for t in thrusters]
    propellers = builder.AddSystem(Propeller(info))
    builder.Connect(propellers.get_spatial_forces_output_port(),
                    plant.get_applied_spatial_force_input_port())
    builder.Connect(plant.get_body_poses_output_port(), propellers.get_body_poses_input_port())
    builder.ExportInput(propellers.get_command_input_port(), "u")
    builder.ExportOutput(plant.get_state_output_port(), "x")
    return builder.Build(), plant, scene_graph, thrusters


def quadrotor_parameters(path: Path | str | None = None) -> tuple[float, float, np.ndarray]:
    """(m kg, arm length L m, inertia I kg m^2 about the centre of mass) read from the file."""
    _, plant, _, thrusters = quadrotor_multibody(path)
    context = plant.CreateDefaultContext()
    base = plant.GetBodyByName(BASE_BODY)
    spatial = base.CalcSpatialInertiaInBodyFrame(context)
    mass = float(spatial.get_mass())
    inertia = spatial.CalcRotationalInertia().CopyToFullMatrix3() \
        if np.allclose(spatial.get_com(), 0.0) else None
    if inertia is None:
        raise ModelElementError(f"{path}: the base link's centre of mass must be at its "
                                "origin (QuadrotorPlant's model)", str(path), element=BASE_BODY)
    arms = [np.linalg.norm(np.array(t.position)[:2]) for t in thrusters]
    if not np.allclose(arms, arms[0]):
        raise ModelElementError(f"{path}: the rotor frames must sit at one arm length from "
                                f"the base, got {arms}", str(path), element="rotor frames")
    return mass, float(arms[0]), inertia


def quadrotor_from_model(force_limit: float = 4.0, path: Path | str | None = None) -> Plant:
    """QuadrotorPlant with the file's m, L, I (k_F, k_M above), 0 <= u_i <= ``force_limit``."""
    force_limit = limit(force_limit, "quadrotor_from_model force_limit", "N")
    mass, arm, inertia = quadrotor_parameters(path)
    system = QuadrotorPlant(mass, arm, inertia, THRUST_RATIO, MOMENT_RATIO)
    return Plant.from_system(system, name="quadrotor_urdf", state_names=STATE_NAMES,
                             input_box=Box([0.0] * 4, [force_limit] * 4))


def hover_command(path: Path | str | None = None) -> float:
    """The hover command per rotor, m g / (4 k_F)."""
    return quadrotor_parameters(path)[0] * 9.81 / (4.0 * THRUST_RATIO)


MULTIBODY_STATE_NAMES = ("roll", "pitch", "yaw", "x", "y", "z", "wx", "wy", "wz", "vx", "vy",
                         "vz")
"""The state of :func:`quadrotor_multibody` (Drake's roll-pitch-yaw floating joint): angular
velocity and velocity in the world frame."""


def _rotation(roll, pitch, yaw) -> np.ndarray:
    """R_WB = Rz(yaw) Ry(pitch) Rx(roll) (Drake's RollPitchYaw), on any scalar type."""
    cr, sr, cp, sp, cy, sy = (np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch),
                              np.cos(yaw), np.sin(yaw))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def rigid_body_field(mass: float, inertia: np.ndarray, thrusters, gravity: float = 9.81):
    r"""f(x, u) of one rigid body under thrusters, in :data:`MULTIBODY_STATE_NAMES`:

    .. math::

        \dot{rpy} = N(rpy)\,\omega_W, \quad \dot p = v, \quad
        I_W \dot\omega_W = \tau_W - \omega_W \times I_W \omega_W, \quad
        m \dot v = R\,\textstyle\sum_i F_i - m g e_z,

    with :math:`I_W = R I_B R^T`, :math:`\tau_W = R \sum_i (p_i \times F_i + s_i k_M u_i a_i)`,
    :math:`F_i = k_F u_i a_i` in the body frame, N the roll-pitch-yaw rate map (singular at
    pitch = +-pi/2)."""
    arms = [(np.array(t.position), np.array(t.axis) / np.linalg.norm(t.axis), t.thrust_ratio,
             t.moment_ratio) for t in thrusters]
    inverse = np.linalg.inv(inertia)

    def vector_field(x, u):
        roll, pitch, yaw = x[0], x[1], x[2]
        w, v = np.array([x[6], x[7], x[8]]), np.array([x[9], x[10], x[11]])
        R = _rotation(roll, pitch, yaw)
        force = sum(a * (kf * u[i]) for i, (p, a, kf, km) in enumerate(arms))
        torque = sum(np.cross(p, a) * (kf * u[i]) + a * (km * u[i])
                     for i, (p, a, kf, km) in enumerate(arms))
        w_B = R.T @ w
        w_dot = R @ (inverse @ (torque - np.cross(w_B, inertia @ w_B)))
        v_dot = R @ force / mass - np.array([0.0, 0.0, gravity])
        cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
        roll_dot = (cy * w[0] + sy * w[1]) / cp
        pitch_dot = -sy * w[0] + cy * w[1]
        yaw_dot = sp * roll_dot + w[2]
        return [roll_dot, pitch_dot, yaw_dot, v[0], v[1], v[2], *w_dot, *v_dot]

    return vector_field


def quadrotor_multibody_plant(force_limit: float = 4.0, path: Path | str | None = None
                              ) -> Plant:
    """The file's quadrotor in its MultibodyPlant coordinates (roll-pitch-yaw floating base)
    as a symbolic Plant (:func:`rigid_body_field` with the file's m, I and rotors, evaluated
    once on Expressions, so that f_batch is the compiled evaluator),
    0 <= u_i <= ``force_limit``; pitch kept in (-1.2, 1.2) rad by its state box."""
    force_limit = limit(force_limit, "quadrotor_multibody_plant force_limit", "N")
    _, plant, _, thrusters = quadrotor_multibody(path)
    mass, _, inertia = quadrotor_parameters(path)
    bound = np.array([np.pi, 1.2, np.pi] + [np.inf] * 9)
    x, u = MakeVectorVariable(12, "x"), MakeVectorVariable(4, "u")
    with np.errstate(invalid="ignore"):  # numpy's object loops raise stale flags on Expressions
        f = rigid_body_field(mass, inertia, thrusters)(
            np.array([Expression(v) for v in x]), np.array([Expression(v) for v in u]))
    return Plant.from_symbolic(x, u, np.array(f), state_names=MULTIBODY_STATE_NAMES,
                               input_names=tuple(f"u{k + 1}" for k in range(4)),
                               input_box=Box([0.0] * 4, [force_limit] * 4),
                               state_box=Box(-bound, bound), name="quadrotor_multibody")
