r"""The numeric route: f(x, u) of a MultibodyPlant evaluated by Drake, in double and AutoDiffXd.

State x = (q, v), input u the actuation (one entry per actuator), and

.. math::

    \dot x = f(x, u) = \begin{bmatrix} N(q)\,v \\
        M(q)^{-1}\big(\tau_{app}(q, v) + B u - C(q, v)\,v\big) \end{bmatrix},

exactly what ``MultibodyPlant.EvalTimeDerivatives`` computes (Drake's O(n) articulated
body algorithm; no mass matrix is inverted by us). :class:`MultibodyVectorField` is the
``vector_field`` of such a Plant (``Plant.from_multibody(..., route="numeric")``, or
``route="auto"`` where the symbolic solve is out of reach):

- called on floats it evaluates the plant's double context; on ``AutoDiffXd`` entries an
  AutoDiffXd copy of the Diagram (so ``Plant.jacobians``, Drake's ``DirectCollocation``
  and the multiple-shooting AutoDiff path work); on Expressions it raises
  :class:`~systems.errors.SymbolicFormError` (there are none);
- :meth:`batch` evaluates N points (the ``f_batch`` of replays, judges, Monte-Carlo);
- :meth:`derivatives` gives F (n, K) and [A B] (K, n, n + m) at K points, by AutoDiffXd
  seeded with the n + m directions (exact to rounding), for the trajectory optimizers;
- :meth:`drake_system` builds a new Diagram of the MultibodyPlant (time step 0) with its
  SceneGraph, input port 0 "u", output port 0 "x" (Linearize, both LQRs, closed loops);
- :meth:`disturbed_drake_system` is x' = f(x, u) + w as a LeafSystem evaluated through
  the double context (simulation only: it does not convert to AutoDiffXd).

The Plant reaches the MultibodyPlant and a context through ``plant.numeric_field.plant``
and ``plant.numeric_field.context`` (and ``autodiff_plant``, ``autodiff_context``). It
pickles as its :class:`~systems.plants.multibody_load.MultibodySource` (a field built
from a MultibodyPlant object does not pickle: pass the model file).
"""

from __future__ import annotations

import hashlib
import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.multibody.plant import MultibodyPlant
from pydrake.symbolic import Expression, Variable
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem

from systems.box import Box
from systems.errors import (
    DimensionError,
    ModelElementError,
    ParameterTypeError,
    SymbolicFormError,
)
from systems.plants.multibody_load import (
    build_multibody,
    check_multibody_elements,
)

_log = logging.getLogger(__name__)

FINGERPRINT_POINTS = 6
"""Seeded random points at which f is hashed into the plant's identity."""


class MultibodyVectorField:
    """f(x, u) of a MultibodyPlant by Drake (see module docstring).

    Parameters
    ----------
    source : MultibodySource or MultibodyPlant
        Where the model comes from (a finalized continuous MultibodyPlant object is
        evaluated in place; it has no SceneGraph of ours, and does not pickle).

    Attributes
    ----------
    plant : MultibodyPlant
        The double plant every evaluation uses (continuous, time step 0).
    context : Context
        Its context inside the evaluation Diagram (``plant.GetMyContextFromRoot`` of
        ``root_context``); the last evaluated (x, u) is set in it.
    loaded : LoadedMultibody or None
        The Diagram (plant + SceneGraph) the evaluations run in (None for a plant object).
    n, m : int
    """

    def __init__(self, source):
        if isinstance(source, MultibodyPlant):
            check_multibody_elements(source, None, source.get_name() or "MultibodyPlant")
            self.source, self.loaded, self.plant = None, None, source
            self._root = source
        else:
            self.source = source
            self.loaded = build_multibody(source)
            self.plant = self.loaded.plant
            self._root = self.loaded.diagram
        self.root_context = self._root.CreateDefaultContext()
        self.context = (self.root_context if self.loaded is None
                        else self.plant.GetMyMutableContextFromRoot(self.root_context))
        self.nq, self.nv = self.plant.num_positions(), self.plant.num_velocities()
        self.n, self.m = self.nq + self.nv, self.plant.num_actuators()
        self._fixed_u = self.plant.get_actuation_input_port().FixValue(
            self.context, np.zeros(self.m))
        self._autodiff = None
        if self.loaded is None:
            self._check_standalone()

    def _check_standalone(self) -> None:
        """A plant object is evaluated in its own context: refuse one that needs its diagram."""
        try:
            self.evaluate(np.zeros(self.n), np.zeros(self.m))
        except RuntimeError as error:
            first = (str(error).strip().splitlines() or [""])[0]
            raise ModelElementError(
                f"{self.label}: the MultibodyPlant cannot be evaluated on its own ({first}); "
                "pass its model file to Plant.from_multibody (it is loaded with its own "
                "SceneGraph)", self.label, element="geometry_query") from None
        if self.plant.geometry_source_is_registered():
            _log.info("%s: a plant object is evaluated without its SceneGraph; pass the "
                      "file for the model's geometry in animations", self.label)

    # -- evaluation --------------------------------------------------------------------

    def evaluate(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """f(x, u) at one point in double: ``EvalTimeDerivatives`` of the plant's context."""
        self.plant.SetPositionsAndVelocities(self.context, x)
        self._fixed_u.GetMutableData().get_mutable_value().SetFromVector(u)
        return self.plant.EvalTimeDerivatives(self.context).CopyToVector()

    def __call__(self, x, u):
        """f(x, u) in the scalar type of x and u: floats, float arrays (a batch) or AutoDiffXd."""
        x_list, u_list = list(x), list(u)
        entries = x_list + u_list
        if any(isinstance(e, Expression | Variable) for e in entries):
            raise SymbolicFormError(
                "a numeric-route plant (a MultibodyPlant evaluated by Drake) has no symbolic "
                "Expressions; this step needs them. Use the step's numeric option (e.g. "
                "derivatives='generated'), or the symbolic route (Plant.from_multibody(..., "
                "route='symbolic'), nv <= 3)")
        if any(isinstance(e, AutoDiffXd) for e in entries):
            return self._evaluate_autodiff(x_list, u_list)
        if any(np.ndim(e) > 0 for e in entries):
            return self.batch(x_list, u_list)
        unknown = sorted({type(e).__name__ for e in entries
                          if not isinstance(e, int | float | np.integer | np.floating)})
        if unknown:
            raise ParameterTypeError(
                f"{self.label}: a numeric-route plant evaluates f on floats, float arrays and "
                f"AutoDiffXd, not on {unknown}")
        return self.evaluate(np.asarray(x_list, float), np.asarray(u_list, float))

    def batch(self, x, u) -> np.ndarray:
        """f at N points: x a sequence of n arrays of N values, u of m; returns (n, N)."""
        X = np.atleast_2d(np.asarray(x, dtype=float))
        if X.shape[0] != self.n:
            raise DimensionError(f"{self.label}: x has {X.shape[0]} components, n = {self.n}")
        U = np.broadcast_to(np.asarray(u, dtype=float).reshape(self.m, -1),
                            (self.m, X.shape[1]))
        out = np.empty(X.shape)
        for k in range(X.shape[1]):
            out[:, k] = self.evaluate(X[:, k], U[:, k])
        return out

    def derivatives(self, X: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """F (n, K) and J = [A B] (K, n, n + m) at the columns of X (n, K), U (m, K)."""
        plant, context, fixed = self._autodiff_parts()
        K = X.shape[1]
        F, J = np.empty((self.n, K)), np.empty((K, self.n, self.n + self.m))
        for k in range(K):
            seeded = InitializeAutoDiff(np.concatenate([X[:, k], U[:, k]])).reshape(-1)
            plant.SetPositionsAndVelocities(context, seeded[:self.n])
            fixed.GetMutableData().get_mutable_value().SetFromVector(seeded[self.n:])
            xdot = plant.EvalTimeDerivatives(context).CopyToVector()
            F[:, k] = ExtractValue(xdot).reshape(-1)
            gradient = ExtractGradient(xdot)  # (n, n + m); (n, 0) if nothing depends
            J[k] = 0.0
            J[k, :, :gradient.shape[1]] = gradient
        return F, J

    def jacobians(self, x, u) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) = (df/dx, df/du) at one point."""
        _, J = self.derivatives(np.asarray(x, float)[:, None], np.asarray(u, float)[:, None])
        return J[0, :, :self.n], J[0, :, self.n:]

    def _evaluate_autodiff(self, x, u) -> np.ndarray:
        plant, context, fixed = self._autodiff_parts()
        lift = [e if isinstance(e, AutoDiffXd) else AutoDiffXd(float(e)) for e in x + u]
        plant.SetPositionsAndVelocities(context, np.array(lift[:self.n], dtype=object))
        inputs = np.array(lift[self.n:], dtype=object)
        fixed.GetMutableData().get_mutable_value().SetFromVector(inputs)
        return plant.EvalTimeDerivatives(context).CopyToVector()

    def _autodiff_parts(self):
        if self._autodiff is None:
            root = self._root.ToAutoDiffXd()
            plant = (root if self.loaded is None
                     else root.GetSubsystemByName(self.plant.get_name()))
            root_context = root.CreateDefaultContext()
            context = plant.GetMyMutableContextFromRoot(root_context)
            fixed = plant.get_actuation_input_port().FixValue(
                context, np.array([AutoDiffXd(0.0)] * self.m, dtype=object))
            self._autodiff = (plant, context, fixed, root, root_context)
        return self._autodiff[:3]

    @property
    def autodiff_plant(self):
        """The AutoDiffXd MultibodyPlant (converted once, on first use)."""
        return self._autodiff_parts()[0]

    @property
    def autodiff_context(self):
        """Its context (inside the AutoDiffXd Diagram)."""
        return self._autodiff_parts()[1]

    # -- structure, identity ----------------------------------------------------------

    def mask(self) -> np.ndarray:
        """(n, n + m) bool: entries of [A B] that may be nonzero (q' = N(q) v has no u)."""
        mask = np.ones((self.n, self.n + self.m), dtype=bool)
        mask[:self.nq, self.n:] = False
        return mask

    def fingerprint(self) -> str:
        """SHA-256 of f at seeded points (12 significant digits): the same model gives the
        same value whatever path or process loaded it, another model (or a model with
        other masses) another."""
        rng = np.random.default_rng(0)
        values = [f"numeric n={self.n} m={self.m}"]
        for _ in range(FINGERPRINT_POINTS):
            x = np.concatenate([rng.uniform(-1.0, 1.0, self.nq), rng.uniform(-1, 1, self.nv)])
            values.append(" ".join(f"{v:.12e}" for v in self.evaluate(x, rng.uniform(
                -1.0, 1.0, self.m))))
        return hashlib.sha256("\n".join(values).encode()).hexdigest()

    @property
    def label(self) -> str:
        return self.source.label if self.source is not None else (
            self.plant.get_name() or "MultibodyPlant")

    # -- Drake systems ----------------------------------------------------------------

    def drake_system(self, name: str):
        """A new Diagram: MultibodyPlant (time step 0) + SceneGraph, ports "u" (0), "x" (0)."""
        if self.loaded is None:
            builder = DiagramBuilder()
            plant = builder.AddSystem(self.plant.Clone())
            builder.ExportInput(plant.get_actuation_input_port(), "u")
            builder.ExportOutput(plant.get_state_output_port(), "x")
            diagram = builder.Build()
        else:
            diagram = build_multibody(self.source).diagram
        diagram.set_name(name)
        return diagram

    def disturbed_drake_system(self, name: str):
        """x' = f(x, u) + w as a LeafSystem: inputs "u" (0), "w" (1), output "x" (0)."""
        system = DisturbedMultibody(MultibodyVectorField(self.source) if self.source
                                    is not None else self)
        system.set_name(f"{name}_disturbed")
        return system

    def __reduce__(self):
        if self.source is None:
            raise TypeError(f"{self.label}: a numeric plant built from a MultibodyPlant object "
                            "does not pickle (worker processes rebuild plants); pass the model "
                            "file or URL to Plant.from_multibody")
        return (MultibodyVectorField, (self.source,))

    def __repr__(self) -> str:
        return f"MultibodyVectorField({self.label!r}, n={self.n}, m={self.m})"


@dataclass(frozen=True)
class NumericModel:
    """What the numeric route hands to ``Plant``: the Drake-evaluated f with names and boxes.

    The fields are the arguments of ``Plant(name, vector_field, state_names, input_names,
    input_box, state_box)``, as in :class:`~systems.plants.symbolic.SymbolicModel`.
    """

    name: str
    vector_field: MultibodyVectorField
    state_names: Sequence[str]
    input_names: Sequence[str]
    input_box: Box
    state_box: Box | None = None


class DisturbedMultibody(LeafSystem):
    """x' = f(x, u) + w with f from a :class:`MultibodyVectorField` (double only)."""

    def __init__(self, field: MultibodyVectorField):
        super().__init__()
        self._field = field
        n, m = field.n, field.m
        self.DeclareContinuousState(n)
        self._u = self.DeclareVectorInputPort("u", m)
        self._w = self.DeclareVectorInputPort("w", n)
        self.DeclareVectorOutputPort("x", n, self._copy_state,
                                     prerequisites_of_calc={self.xc_ticket()})

    def _copy_state(self, context, output: BasicVector) -> None:
        output.SetFromVector(context.get_continuous_state_vector().CopyToVector())

    def DoCalcTimeDerivatives(self, context, derivatives) -> None:  # noqa: N802 - Drake's name
        x = context.get_continuous_state_vector().CopyToVector()
        u = self._u.Eval(context)
        w = self._w.Eval(context)
        derivatives.get_mutable_vector().SetFromVector(self._field.evaluate(x, u) + w)
