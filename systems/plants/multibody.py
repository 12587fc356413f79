r"""A plant from a MultibodyPlant: an SDF or URDF file, a ``package://`` URL, or a plant.

State x = (q, v) (positions, then velocities, named by the plant's
``GetStateNames``), input u the ``actuation`` port (one entry per actuator,
named by ``GetActuatorNames``), and

.. math::

    \dot q = N(q) v, \qquad M(q)\,\dot v = \tau_{app}(q, v) + B u - C(q, v) v ,

with M(q) from ``CalcMassMatrixViaInverseDynamics``, C(q, v) v from
``CalcBiasTerm``, B from ``MakeActuationMatrix`` and tau_app the generalized
forces of every force element (gravity, as ``CalcGravityGeneralizedForces``
gives it, springs) and of joint damping (``CalcForceElementsContribution`` +
``CalcGeneralizedForces``; gravity alone would miss the 0.1 joint damping of
Acrobot.urdf), all evaluated on the *symbolic* plant (``ToSymbolic()`` followed
by ``EvalTimeDerivatives`` fails: "environment does not have an entry for the
variable"). Each entry is brought to a trigonometric normal form
(:mod:`systems.plants.trigonometric`) and M v' = r is solved exactly by
Cramer's rule, v'_k = det(M_k) / det(M), for nv <= ``MAX_VELOCITIES`` (the
expressions grow as nv!); larger models, floating bases, joints with nq != nv
(ball, quaternion), models without actuators and discrete-time plants are
refused with :class:`~systems.errors.PlantConversionError` on this route.

Two routes. ``route="symbolic"`` is the exact solve above; ``route="numeric"`` leaves f to
Drake (:mod:`systems.plants.multibody_field`: ``EvalTimeDerivatives`` in double and
AutoDiffXd, the MultibodyPlant with its SceneGraph as the Drake system), for any number of
velocities, roll-pitch-yaw floating bases (:mod:`systems.plants.multibody_load`) and models
given as files with any time step (parsed continuous). ``route="auto"`` (the default) takes
the symbolic route where it is in reach (nv <= ``MAX_VELOCITIES``, no floating base, f
within the size guard of :mod:`systems.plants.expression_size`) and the numeric one
otherwise.

Input bounds default to the actuators' effort limits (unbounded where a model
gives none). Joint limits are not part of the continuous-time dynamics (Drake
enforces them only in discrete time). Massless bodies welded to the world
(URDF base links) are given unit mass on the symbolic plant, which changes
nothing (they do not move) and avoids Drake's symbolic 1/0. Finally the
symbolic vector field is compared with the MultibodyPlant's own
``EvalTimeDerivatives`` at ``SELF_CHECK_POINTS`` seeded random states and
inputs; a disagreement beyond ``SELF_CHECK_TOLERANCE`` raises.
:func:`multibody_model` returns the plant's data (a
:class:`~systems.plants.symbolic.SymbolicModel`); ``Plant.from_multibody``
builds the Plant from it.
"""

from __future__ import annotations

import logging
from itertools import permutations
from pathlib import Path

import numpy as np
import pydrake.symbolic as sym
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex, JointActuatorIndex, MultibodyForces_

from systems.box import Box
from systems.errors import ExpressionSizeError, PlantConversionError
from systems.plants.multibody_field import MultibodyVectorField, NumericModel
from systems.plants.multibody_load import MultibodySource
from systems.plants.symbolic import SymbolicModel, symbolic_model
from systems.plants.trigonometric import reduce_trigonometric
from systems.validation import one_of

_log = logging.getLogger(__name__)

MAX_VELOCITIES = 3
"""Largest nv solved exactly (Cramer's rule with nv! terms per determinant)."""

ROUTES = ("auto", "symbolic", "numeric")
"""How ``from_multibody`` evaluates f: symbolic where in reach, or always one of the two."""

SELF_CHECK_POINTS = 5
SELF_CHECK_TOLERANCE = 1e-8
"""Relative agreement required between our f and MultibodyPlant's time derivatives."""


def load_multibody(model) -> tuple[MultibodyPlant, str]:
    """A finalized continuous-time MultibodyPlant and a label for messages."""
    if isinstance(model, MultibodyPlant):
        if not model.is_finalized():
            raise PlantConversionError("from_multibody: the MultibodyPlant is not finalized; "
                                       "call Finalize() first", model.get_name())
        return model, model.get_name() or "MultibodyPlant"
    if not isinstance(model, str | Path):
        raise PlantConversionError(f"from_multibody: model must be a file path, a package:// URL "
                                   f"or a MultibodyPlant, got {model!r}", repr(model))
    text = str(model)
    plant = MultibodyPlant(0.0)
    parser = Parser(plant)
    try:
        if "://" in text:
            parser.AddModelsFromUrl(text)
        else:
            if not Path(text).is_file():
                raise PlantConversionError(f"from_multibody: no model file at {text!r}", text)
            parser.AddModels(text)
    except RuntimeError as error:
        raise PlantConversionError(f"from_multibody: Drake could not parse {text!r}: {error}",
                                   text) from None
    plant.Finalize()
    return plant, text


def check_multibody(plant: MultibodyPlant, label: str) -> None:
    """Refuse what this conversion does not support (see module docstring)."""
    if plant.time_step() != 0.0:
        raise PlantConversionError(f"{label}: a discrete MultibodyPlant (time_step = "
                                   f"{plant.time_step()}); build it with time_step = 0", label)
    floating = sorted(plant.get_body(b).name() for b in plant.GetFloatingBaseBodies())
    if floating:
        raise PlantConversionError(
            f"{label}: floating base bodies {floating} (6 free dofs, quaternion states) are not "
            "supported; weld the model to the world (a fixed joint to 'world')", label)
    if plant.num_positions() != plant.num_velocities():
        raise PlantConversionError(
            f"{label}: nq = {plant.num_positions()} != nv = {plant.num_velocities()} (ball or "
            "quaternion joints); only revolute and prismatic joints are supported", label)
    if plant.num_actuators() == 0:
        raise PlantConversionError(
            f"{label}: the model has no actuators, so the plant would have no input; add one "
            "(URDF: a <transmission>; SDF: a joint with an effort limit other than 0)", label)
    if plant.num_velocities() > MAX_VELOCITIES:
        raise PlantConversionError(
            f"{label}: nv = {plant.num_velocities()} velocities; the exact symbolic solve of "
            f"M(q) v' = r supports nv <= {MAX_VELOCITIES} (Cramer's rule, nv! terms per "
            "determinant); use a smaller model", label)


def _prepare_symbolic(plant: MultibodyPlant, label: str):
    symbolic = plant.ToSymbolic()
    context = symbolic.CreateDefaultContext()
    for body in plant.GetBodiesWeldedTo(plant.world_body()):
        if body.index() != plant.world_body().index() and body.default_mass() == 0.0:
            symbolic.get_body(body.index()).SetMass(context, 1.0)  # fixed: no effect, no 1/0
    return symbolic, context


def multibody_dynamics(plant: MultibodyPlant, label: str):
    """(x variables, u variables, f Expressions) of the plant (see module docstring)."""
    nq, nv, nu = plant.num_positions(), plant.num_velocities(), plant.num_actuators()
    q, v = sym.MakeVectorVariable(nq, "q"), sym.MakeVectorVariable(nv, "v")
    u = sym.MakeVectorVariable(nu, "u")
    symbolic, context = _prepare_symbolic(plant, label)
    symbolic.SetPositions(context, q)
    symbolic.SetVelocities(context, v)
    try:
        M = symbolic.CalcMassMatrixViaInverseDynamics(context)
        bias = symbolic.CalcBiasTerm(context)
        forces = MultibodyForces_[sym.Expression](symbolic)
        symbolic.CalcForceElementsContribution(context, forces)
        applied = symbolic.CalcGeneralizedForces(context, forces)
        B = symbolic.MakeActuationMatrix()
        qdot = symbolic.MapVelocityToQDot(context, v)
    except RuntimeError as error:
        massless = _massless_moving_bodies(plant)
        hint = (f"the moving bodies {massless} have no mass: give them one" if massless
                else "the model uses a feature the symbolic conversion does not support")
        raise PlantConversionError(f"{label}: Drake's symbolic dynamics failed ({error}); "
                                   f"{hint}", label) from None
    angles = _revolute_positions(plant, q)
    with np.errstate(invalid="ignore"):  # stale flags of numpy's object loops
        actuation = B @ u
    rhs = [reduce_trigonometric(applied[k] + actuation[k] - bias[k], angles) for k in range(nv)]
    vdot = _solve(M, rhs, angles)
    return np.concatenate([q, v]), u, np.concatenate([qdot, vdot])


def _massless_moving_bodies(plant: MultibodyPlant) -> list[str]:
    fixed = {b.index() for b in plant.GetBodiesWeldedTo(plant.world_body())}
    bodies = (plant.get_body(BodyIndex(k)) for k in range(plant.num_bodies()))
    return [b.name() for b in bodies if b.index() not in fixed and b.default_mass() == 0.0]


def _revolute_positions(plant: MultibodyPlant, q) -> list:
    angles = []
    for index in plant.GetJointIndices():
        joint = plant.get_joint(index)
        if joint.num_positions() == 1 and "revolute" in joint.type_name():
            angles.append(q[joint.position_start()])
    return angles


def _solve(M, rhs, angles) -> list:
    """M v' = rhs by Cramer's rule, each determinant in trigonometric normal form."""
    nv = len(rhs)
    M = [[reduce_trigonometric(M[i, j], angles) for j in range(nv)] for i in range(nv)]
    det = _determinant(M, angles)
    solution = []
    for k in range(nv):
        replaced = [[rhs[i] if j == k else M[i][j] for j in range(nv)] for i in range(nv)]
        solution.append(_determinant(replaced, angles) / det)
    return solution


def _determinant(matrix, angles):
    n = len(matrix)
    total = sym.Expression(0.0)
    for permutation in permutations(range(n)):
        inversions = sum(1 for a in range(n) for b in range(a + 1, n)
                         if permutation[a] > permutation[b])
        term = sym.Expression(-1.0 if inversions % 2 else 1.0)
        for row, column in enumerate(permutation):
            term = term * matrix[row][column]
        total = total + term
    return reduce_trigonometric(total, angles)


def _effort_box(plant: MultibodyPlant) -> Box:
    limits = np.array([plant.get_joint_actuator(JointActuatorIndex(k)).effort_limit()
                       for k in range(plant.num_actuators())])
    return Box(-limits, limits)


def multibody_model(model, name: str | None = None, input_box: Box | None = None,
                    state_box: Box | None = None, state_names=None, input_names=None,
                    route: str = "auto", floating_base: str = "rpy"
                    ) -> SymbolicModel | NumericModel:
    """The plant data of a MultibodyPlant model (see module docstring).

    Parameters
    ----------
    model : str or Path or MultibodyPlant
        A file path, a ``package://`` URL (``package://drake/examples/...``
        ship with the drake wheel), or a finalized continuous-time plant.
    name : str, optional
        Default: the model instance's name (e.g. "CartPole").
    input_box : Box, optional
        Default: +-effort limits of the actuators (unbounded where none is given).
    state_box, state_names, input_names : optional
        Defaults: none, ``GetStateNames(False)``, ``GetActuatorNames(False)``.
    route : str
        "auto", "symbolic" or "numeric" (module docstring).
    floating_base : str
        "rpy" (a free body gets a roll-pitch-yaw floating joint on load) or "refuse".
    """
    one_of(route, "from_multibody route", ROUTES)
    if route != "symbolic":
        field = _numeric_field(model, floating_base)
        plant = field.plant
        floating = len(plant.GetFloatingBaseBodies()) > 0
        if route == "numeric" or floating or plant.num_velocities() > MAX_VELOCITIES:
            return NumericModel(**_names_and_boxes(plant, name, input_box, state_box,
                                                   state_names, input_names), vector_field=field)
    plant, label = load_multibody(model)
    check_multibody(plant, label)
    x, u, f = multibody_dynamics(plant, label)
    try:
        result = symbolic_model(x, u, f, **_names_and_boxes(plant, name, input_box, state_box,
                                                            state_names, input_names))
    except ExpressionSizeError:
        if route == "symbolic":
            raise
        _log.info("from_multibody %s: the symbolic f is too large; the numeric route", label)
        return NumericModel(**_names_and_boxes(field.plant, name, input_box, state_box,
                                               state_names, input_names), vector_field=field)
    self_check(result, plant, label)
    _log.info("from_multibody %s: n = %d, m = %d, %d lines of compiled source", label,
              len(result.state_names), len(result.input_names),
              result.vector_field.source.count("\n"))
    return result


def _numeric_field(model, floating_base: str) -> MultibodyVectorField:
    if isinstance(model, MultibodyPlant):
        load_multibody(model)  # finalized?
        return MultibodyVectorField(model)
    if not isinstance(model, str | Path):
        raise PlantConversionError(f"from_multibody: model must be a file path, a package:// URL "
                                   f"or a MultibodyPlant, got {model!r}", repr(model))
    return MultibodyVectorField(MultibodySource(model=str(model), floating_base=floating_base))


def _names_and_boxes(plant: MultibodyPlant, name, input_box, state_box, state_names,
                     input_names) -> dict:
    """The plant's name, names and boxes, each defaulting to the model's own."""
    if name is None:
        name = plant.GetModelInstanceName(
            plant.get_joint_actuator(JointActuatorIndex(0)).model_instance())
    return dict(
        name=name, state_box=state_box,
        state_names=state_names if state_names is not None else tuple(plant.GetStateNames(False)),
        input_names=input_names if input_names is not None else tuple(
            plant.GetActuatorNames(False)),
        input_box=input_box if input_box is not None else _effort_box(plant))


def self_check(result: SymbolicModel, plant: MultibodyPlant, label: str) -> None:
    """Our f against MultibodyPlant's EvalTimeDerivatives at seeded random points."""
    rng = np.random.default_rng(0)
    context = plant.CreateDefaultContext()
    for _ in range(SELF_CHECK_POINTS):
        x = np.concatenate([rng.uniform(-np.pi, np.pi, plant.num_positions()),
                            rng.uniform(-2.0, 2.0, plant.num_velocities())])
        u = rng.uniform(-1.0, 1.0, plant.num_actuators())
        plant.SetPositionsAndVelocities(context, x)
        plant.get_actuation_input_port().FixValue(context, u)
        expected = plant.EvalTimeDerivatives(context).CopyToVector()
        ours = result.f(x, u)
        if not np.all(np.isfinite(expected)):
            continue  # outside the model's domain: nothing to compare
        error = np.max(np.abs(ours - expected) / (1.0 + np.abs(expected)))
        if not error <= SELF_CHECK_TOLERANCE:
            raise PlantConversionError(
                f"{label}: the symbolic dynamics disagree with MultibodyPlant's by {error:.2e} "
                f"(relative) at x = {x.tolist()}, u = {u.tolist()}; this model uses a feature "
                "the conversion does not capture", label)
