"""A plant defined once by its vector field, and everything derived from it.

Convention (written once, used by every stage): the plant is

    x' = f(x, u) + w,        x in R^n, u in U = [[u_lo, u_hi]] in R^m, w in [[-W, W]],

with an *additive* bounded disturbance w, as in the paper's eq. (4.0.1). A
plant enters in one of four ways, all giving the same ``Plant``:

- ``Plant(name, f, ...)``: ``f(x, u)`` written once with ``np.sin``/``np.cos``/
  ``np.exp`` and plain arithmetic, returning n components;
- ``Plant.from_symbolic(x, u, f)``: Drake ``Variable`` vectors and ``Expression`` s;
- ``Plant.from_multibody(model)``: an SDF/URDF file or ``package://`` URL
  (``systems.plants.multibody``), symbolic where in reach, else on the numeric route
  (``route == "numeric"``: f evaluated by Drake's MultibodyPlant, no Expressions;
  ``numeric_field`` reaches the MultibodyPlant and its context);
- ``Plant.from_system(system)``: any Drake System that converts to symbolic
  (``systems.plants.drake_system``).

Those converters return plain data (a :class:`~systems.plants.symbolic.SymbolicModel`)
and ``Plant.from_model`` builds the Plant: this module imports them, never the other way.
The last three compile their Expressions into one Python function
(``systems.plants.compiled``). f is evaluated on floats, numpy arrays (a
batch: ``x[i]`` is a vector of N values), AutoDiffXd and Expressions; from it come

- the Drake LeafSystem, a C++ ``SymbolicVectorSystem``, scalar-convertible to
  AutoDiffXd and Expression (DirectCollocation, Linearize and both LQRs need
  that), and simulated in C++ rather than through Python callbacks,
- the vectorized numpy evaluator ``f_batch(X, U, W)`` over (N, n) arrays,
- Jacobians by automatic differentiation and the linearization at an
  equilibrium,
- the growth-bound matrix L(u) of eq. (4.1.16): the plant's hand-written one
  if it has one, else derived by interval arithmetic on the symbolic Jacobian
  (``systems.plants.derived_growth_bound``); ``check_growth_bound`` compares
  the two.
"""

from __future__ import annotations

import hashlib
import logging
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff
from pydrake.symbolic import MakeVectorVariable
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Multiplexer, SymbolicVectorSystem

from systems.box import Box
from systems.errors import (
    DimensionError,
    GrowthBoundError,
    NotAnEquilibriumError,
    ParameterError,
    PlantConversionError,
    SymbolicFormError,
)
from systems.plants.arguments import (
    as_batch,
    as_vector,
    input_batch,
    names,
)
from systems.plants.compiled import CompiledVectorField
from systems.plants.derived_growth_bound import DerivedGrowthBound
from systems.plants.drake_system import system_model
from systems.plants.growth_bound_check import check_growth_bound
from systems.plants.multibody import multibody_model
from systems.plants.multibody_field import MultibodyVectorField, NumericModel
from systems.plants.symbolic import (
    SymbolicModel,
    described,
    symbolic_model,
    symbolic_vector_field,
)
from systems.validation import instance_of, positive_real

_log = logging.getLogger(__name__)

VectorField = Callable[[Sequence[Any], Sequence[Any]], Sequence[Any]]
"""f(x, u) -> n components; x, u are indexable; entries floats, arrays, AutoDiffXd or Expression."""

GrowthBound = Callable[[np.ndarray, Box], np.ndarray]
"""L(u, state_box) -> (n, n) matrix satisfying eq. (4.1.16) for all x in state_box."""

EQUILIBRIUM_TOLERANCE = 1e-8
"""Default bound on |f(x, u)|_inf for (x, u) to count as an equilibrium."""


class Plant:
    """A continuous-time plant x' = f(x, u) + w defined by one vector field.

    Parameters
    ----------
    name : str
        Used for the Drake system's name and in messages.
    vector_field : callable
        ``f(x, u)`` returning n components (see module docstring).
    state_names, input_names : sequence of str
        Their lengths fix n >= 1 and m >= 0 (m = 0: an autonomous system, which
        simulates and linearizes, with B of shape (n, 0), but has no input port).
    input_box : Box
        The admissible inputs U (eq. 2.2.2d); may be unbounded.
    state_box : Box, optional
        A default workspace X for trajectory problems and abstractions.
    growth_bound : callable, optional
        ``L(u, state_box)``, an (n, n) matrix with L_ii >= D_i f_i and
        L_ij >= |D_j f_i| (i != j) for all x in the box (eq. 4.1.16). Without
        it, ``growth_bound_matrix`` derives one from the symbolic Jacobian.
    """

    def __init__(
        self,
        name: str,
        vector_field: VectorField,
        state_names: Sequence[str],
        input_names: Sequence[str],
        input_box: Box,
        state_box: Box | None = None,
        growth_bound: GrowthBound | None = None,
    ):
        self.name = instance_of(name, "Plant name", str)
        if not callable(vector_field):
            raise ParameterError(f"{name}: vector_field must be a callable f(x, u), got "
                                 f"{vector_field!r}")
        if growth_bound is not None and not callable(growth_bound):
            raise ParameterError(f"{name}: growth_bound must be a callable L(u, box) or None, "
                                 f"got {growth_bound!r}")
        self.state_names = names(state_names, "state_names", name)
        self.input_names = names(input_names, "input_names", name)
        self.n = len(self.state_names)
        self.m = len(self.input_names)
        if self.n == 0:
            raise DimensionError(f"{name}: a plant needs at least one state")
        instance_of(input_box, f"{name}: input_box", Box)
        if input_box.dim != self.m:
            raise DimensionError(f"{name}: input_box has dimension {input_box.dim}, m = {self.m}")
        if state_box is not None:
            instance_of(state_box, f"{name}: state_box", Box)
            if state_box.dim != self.n:
                raise DimensionError(f"{name}: state_box has dimension {state_box.dim}, "
                                     f"n = {self.n}")
        self.input_box = input_box
        self.state_box = state_box
        if type(self) is Plant:
            self._constructor_args = (name, vector_field, state_names, input_names, input_box,
                                      state_box, growth_bound)
        self._vector_field = vector_field
        # A compiled field has a numpy-only twin for batches; a hand-written f is its own.
        self._batch_field = (vector_field.batch if isinstance(vector_field, CompiledVectorField)
                             else vector_field)
        self._growth_bound = growth_bound
        self._derived_bound = None
        self._compiled = vector_field if isinstance(vector_field, CompiledVectorField) else None
        # The numeric route (Drake evaluates f): no Expressions, no compiled evaluator.
        self._numeric = vector_field if isinstance(vector_field, MultibodyVectorField) else None
        if self._numeric is not None:
            self._batch_field = vector_field.batch
        self._x_vars = MakeVectorVariable(self.n, "x")
        self._u_vars = MakeVectorVariable(self.m, "u")
        self._f_expr = (None if self._numeric is not None
                        else symbolic_vector_field(self.vector_field, self._x_vars, self._u_vars,
                                                   self.name))

    # -- constructors from Drake's world ---------------------------------------------------

    @classmethod
    def from_symbolic(cls, x, u, f, state_names=None, input_names=None, input_box=None,
                      state_box=None, name: str = "symbolic_plant") -> Plant:
        """A plant from Drake Variables ``x`` (n), ``u`` (m) and Expressions ``f`` (n).

        See :func:`systems.plants.symbolic.symbolic_model`.
        """
        return Plant.from_model(symbolic_model(
            x, u, f, state_names=state_names, input_names=input_names, input_box=input_box,
            state_box=state_box, name=name))

    @classmethod
    def from_multibody(cls, model, name: str | None = None, input_box=None, state_box=None,
                       state_names=None, input_names=None, route: str = "auto",
                       growth_bound: GrowthBound | None = None,
                       floating_base: str = "rpy") -> Plant:
        """A plant from an SDF/URDF file, a ``package://`` URL or a MultibodyPlant.

        ``route``: "symbolic" (exact Expressions, nv <= 3), "numeric" (Drake evaluates f:
        :mod:`systems.plants.multibody_field`) or "auto" (symbolic where it is in reach).
        ``growth_bound``: a hand-written L(u, box) (the abstraction needs one on the numeric
        route). ``floating_base``: "rpy" or "refuse" (:mod:`systems.plants.multibody_load`).
        See :func:`systems.plants.multibody.multibody_model`.
        """
        return Plant.from_model(multibody_model(
            model, name=name, input_box=input_box, state_box=state_box, state_names=state_names,
            input_names=input_names, route=route, floating_base=floating_base), growth_bound)

    @classmethod
    def from_system(cls, system, context=None, name: str | None = None, input_box=None,
                    state_box=None, state_names=None, input_names=None) -> Plant:
        """A plant from a Drake System that converts to symbolic (e.g. ``AcrobotPlant()``).

        See :func:`systems.plants.drake_system.system_model`.
        """
        return Plant.from_model(system_model(
            system, context=context, name=name, input_box=input_box, state_box=state_box,
            state_names=state_names, input_names=input_names))

    @classmethod
    def from_model(cls, model: SymbolicModel | NumericModel,
                   growth_bound: GrowthBound | None = None) -> Plant:
        """The Plant of a converter's data (a compiled or numeric f with its names and boxes)."""
        instance_of(model, "from_model: model", (SymbolicModel, NumericModel))
        return Plant(name=model.name, vector_field=model.vector_field,
                     state_names=model.state_names, input_names=model.input_names,
                     input_box=model.input_box, state_box=model.state_box,
                     growth_bound=growth_bound)

    @property
    def route(self) -> str:
        """"symbolic" (f as Expressions) or "numeric" (f evaluated by Drake's MultibodyPlant)."""
        return "symbolic" if self._numeric is None else "numeric"

    @property
    def numeric_field(self) -> MultibodyVectorField | None:
        """The numeric route's evaluator (``.plant`` the MultibodyPlant, ``.context`` its
        context, ``.derivatives(X, U)``); None on the symbolic route."""
        return self._numeric

    # -- the vector field in every scalar type ---------------------------------

    def vector_field(self, x, u) -> np.ndarray:
        """f(x, u) for one point, in the scalar type of x and u (float, AutoDiffXd, Expression)."""
        # numpy's object loops over Drake scalars raise stale floating-point flags as
        # warnings; they carry no information about these values.
        with np.errstate(invalid="ignore"):
            out = self._vector_field(x, u)
        if len(out) != self.n:
            raise DimensionError(f"{self.name}: f returned {len(out)} components, n = {self.n}")
        return np.array(list(out))

    def f(self, x, u, w=None) -> np.ndarray:
        """x' = f(x, u) + w at one point, as floats."""
        x = as_vector(x, self.n, "x")
        u = as_vector(u, self.m, "u")
        xdot = self.vector_field(x, u).astype(float)
        if w is not None:
            xdot = xdot + as_vector(w, self.n, "w")
        return xdot

    def f_batch(self, X, U, W=None) -> np.ndarray:
        """Vectorized x' = f(X, U) + W over N points: X (N, n), U (N, m) or (m,), W like X."""
        X = as_batch(X, self.n, "X")
        U = input_batch(U, X.shape[0], self.m)
        components = self._batch_field(X.T, U.T)
        if len(components) != self.n:
            raise DimensionError(f"{self.name}: f returned {len(components)} components, "
                                 f"n = {self.n}")
        xdot = np.empty_like(X)
        for i, value in enumerate(components):
            xdot[:, i] = value  # broadcasts constant components such as 0 or 1
        if W is not None:
            W = np.asarray(W, dtype=float)
            if W.shape not in (X.shape, (self.n,)):
                raise DimensionError(f"W must have shape {X.shape} (like X) or ({self.n},), got "
                                     f"{W.shape}")
            xdot += W
        return xdot

    @property
    def symbolic_dynamics(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x variables, u variables, f(x, u) Expressions); SymbolicFormError if numeric."""
        self._require_symbolic("its symbolic dynamics")
        return self._x_vars, self._u_vars, self._f_expr

    def _require_symbolic(self, what: str) -> None:
        if self._numeric is not None:
            raise SymbolicFormError(
                f"{self.name}: {what} needs f as Expressions, and this plant is on the "
                "numeric route (Drake evaluates its MultibodyPlant); use a numeric option of "
                "the step, or Plant.from_multibody(..., route='symbolic') where nv <= 3")

    def compiled_vector_field(self) -> CompiledVectorField:
        """f compiled from its Expressions: ``.source`` is the Python text, ``.batch`` numpy's."""
        self._require_symbolic("the compiled vector field")
        if self._compiled is None:
            self._compiled = CompiledVectorField.from_expressions(self._x_vars, self._u_vars,
                                                                  self._f_expr)
        return self._compiled

    # -- Drake systems ----------------------------------------------------------

    def drake_system(self) -> SymbolicVectorSystem:
        """The plant as a Drake LeafSystem: input port 0 is u (if m > 0), output port 0 is x.

        Raises PlantConversionError, naming the plant and chained to Drake's error, if Drake
        refuses the dynamics. On the numeric route: the MultibodyPlant (time step 0) with its
        SceneGraph in a new Diagram (ports "u" and "x").
        """
        if self._numeric is not None:
            return self._numeric.drake_system(self.name)
        try:
            system = SymbolicVectorSystem(
                state=self._x_vars, input=self._u_vars, dynamics=self._f_expr,
                output=self._x_vars)
        except (Exception, SystemExit) as error:  # Drake reports some errors as SystemExit
            raise PlantConversionError(
                f"{self.name}: Drake's SymbolicVectorSystem refused the dynamics f(x, u): "
                f"{described(error)}", source=self.name) from error
        system.set_name(self.name)
        return system

    def disturbed_drake_system(self) -> Diagram:
        """x' = f(x, u) + w as a Drake system with input ports "u", "w" and output port "x".

        Inside is one SymbolicVectorSystem on the stacked input [u; w] (so the
        whole stays scalar-convertible), fed by a Multiplexer. On the numeric route a
        LeafSystem evaluating the MultibodyPlant (double only: for simulation).
        """
        if self._numeric is not None:
            return self._numeric.disturbed_drake_system(self.name)
        w_vars = MakeVectorVariable(self.n, "w")
        disturbed = np.array([f_i + w_i for f_i, w_i in zip(self._f_expr, w_vars, strict=True)])
        inner = SymbolicVectorSystem(
            state=self._x_vars,
            input=np.concatenate([self._u_vars, w_vars]),
            dynamics=disturbed,
            output=self._x_vars,
        )
        inner.set_name(f"{self.name}_dynamics")
        builder = DiagramBuilder()
        builder.AddSystem(inner)
        mux = builder.AddSystem(Multiplexer([self.m, self.n]))
        builder.Connect(mux.get_output_port(0), inner.get_input_port(0))
        builder.ExportInput(mux.get_input_port(0), "u")
        builder.ExportInput(mux.get_input_port(1), "w")
        builder.ExportOutput(inner.get_output_port(0), "x")
        diagram = builder.Build()
        diagram.set_name(f"{self.name}_disturbed")
        return diagram

    # -- derivatives ------------------------------------------------------------

    def jacobians(self, x, u) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) = (df/dx, df/du) at (x, u), by forward-mode automatic differentiation."""
        x = as_vector(x, self.n, "x")
        u = as_vector(u, self.m, "u")
        if self._numeric is not None:
            return self._numeric.jacobians(x, u)
        xu = InitializeAutoDiff(np.concatenate([x, u])).reshape(-1)
        f_ad = self.vector_field(xu[: self.n], xu[self.n :])
        gradient = ExtractGradient(np.array([_to_autodiff(v, xu[0]) for v in f_ad]))
        return gradient[:, : self.n], gradient[:, self.n :]

    def residual(self, x, u) -> np.ndarray:
        """f(x, u): zero exactly at equilibria."""
        return self.f(x, u)

    def check_equilibrium(self, x, u, tolerance: float = EQUILIBRIUM_TOLERANCE) -> None:
        """Raise NotAnEquilibriumError naming the residual if |f(x, u)|_inf > tolerance."""
        tolerance = positive_real(tolerance, "equilibrium tolerance", allow_inf=True,
                                  fix="give a tolerance > 0 such as 1e-8")
        r = self.residual(x, u)
        if not np.max(np.abs(r)) <= tolerance:
            raise NotAnEquilibriumError(
                f"{self.name}: (x, u) = ({np.asarray(x).tolist()}, {np.asarray(u).tolist()}) is "
                f"not an equilibrium: f(x, u) = {r.tolist()} (|f|_inf = {np.max(np.abs(r)):.3e} > "
                f"tolerance {tolerance:.1e}); choose u with f(x, u) = 0 or another goal state",
                residual=r,
            )

    def linearize(
        self, x, u, tolerance: float = EQUILIBRIUM_TOLERANCE
    ) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) of the linearization at an equilibrium (x, u); raises if it is not one."""
        self.check_equilibrium(x, u, tolerance)
        return self.jacobians(x, u)

    # -- growth bound ------------------------------------------------------------

    def growth_bound_matrix(self, u, state_box: Box | None = None) -> np.ndarray:
        """L(u) of eq. (4.1.16) valid over ``state_box`` (default: the plant's state box).

        ``u`` is an input value (m,) or an input cell (a Box). The hand-written
        L(u) is used if the plant has one (it takes values: a cell must then be
        a single point), else the derived one (``derived_growth_bound_matrix``).
        """
        box = self._growth_box(state_box)
        if self._growth_bound is None:
            return self.derived_growth_bound_matrix(u, box)
        if isinstance(u, Box):
            if not np.array_equal(u.lower, u.upper):
                raise ParameterError(
                    f"{self.name}: its hand-written growth bound takes one input value, not the "
                    f"cell {u}; pass the cell's value, or use derived_growth_bound_matrix(cell, "
                    "box), which bounds over the whole cell")
            u = u.lower
        L = np.asarray(self._growth_bound(as_vector(u, self.m, "u"), box), dtype=float)
        if L.shape != (self.n, self.n):
            raise DimensionError(f"{self.name}: L(u) has shape {L.shape}, expected ({self.n},)*2")
        return L

    def derived_growth_bound_matrix(self, u, state_box: Box | None = None,
                                    splits: int = 1) -> np.ndarray:
        """L(u) by interval arithmetic on the symbolic Jacobian, over the state box.

        ``u`` an input value or cell (Box); ``splits`` cuts each state dimension the
        Jacobian depends on into that many pieces (tighter). See
        :mod:`systems.plants.derived_growth_bound`.
        """
        return self.derived_growth_bound().matrix(u, self._growth_box(state_box), splits)

    def derived_growth_bound(self):
        """The :class:`~systems.plants.derived_growth_bound.DerivedGrowthBound` of f (cached)."""
        if self._numeric is not None:
            raise GrowthBoundError(
                f"{self.name}: a numeric-route plant has no symbolic Jacobian to bound by "
                "interval arithmetic, so no sound growth bound L(u) can be derived; pass a "
                "hand-written one, Plant.from_multibody(..., growth_bound=L) with L(u, box) "
                "an (n, n) matrix satisfying eq. (4.1.16) over the box")
        if self._derived_bound is None:
            self._derived_bound = DerivedGrowthBound(self._x_vars, self._u_vars, self._f_expr,
                                                     self.state_names, self.input_names,
                                                     self.name)
        return self._derived_bound

    def check_growth_bound(self, state_box: Box | None = None, inputs=None, count: int = 3):
        """Compare the hand-written L(u) with the derived one; log a warning where it is smaller.

        See :func:`systems.plants.growth_bound_check.check_growth_bound`.
        """
        return check_growth_bound(self, self._growth_box(state_box), inputs, count)

    def _growth_box(self, state_box: Box | None) -> Box:
        box = state_box if state_box is not None else self.state_box
        if box is None:
            raise ParameterError(f"{self.name}: the growth bound needs a state_box (the plant "
                                 "has none); pass one")
        instance_of(box, "state_box", Box)
        if box.dim != self.n:
            raise DimensionError(f"state_box has dimension {box.dim}, n = {self.n}")
        return box

    @property
    def has_growth_bound(self) -> bool:
        """Whether a hand-written L(u) was given (without one, L(u) is derived)."""
        return self._growth_bound is not None

    def identity(self) -> dict:
        """What a saved result made for this plant records, and checks when bound to a plant.

        Name, n, m, state and input names, the input and state boxes, and a
        SHA-256 of the symbolic vector field (so a pendulum of another mass
        differs even under the same name). Plain JSON data.
        """
        dynamics = (self._numeric.fingerprint() if self._numeric is not None
                     else "\n".join(str(e) for e in self._f_expr))
        return {
            "kind": "plant",
            "plant": self.name,
            "n": self.n,
            "m": self.m,
            "state_names": list(self.state_names),
            "input_names": list(self.input_names),
            "input_lower": self.input_box.lower.tolist(),
            "input_upper": self.input_box.upper.tolist(),
            "state_lower": None if self.state_box is None else self.state_box.lower.tolist(),
            "state_upper": None if self.state_box is None else self.state_box.upper.tolist(),
            "dynamics_sha256": hashlib.sha256(dynamics.encode()).hexdigest(),
        }

    def __reduce__(self):
        """Pickle by reconstruction (worker processes rebuild plants; Drake objects don't pickle).

        A subclass sets ``self._constructor_args`` to the arguments of its own
        ``__init__``; a plain Plant pickles if its callables are module-level
        functions or compiled vector fields (which pickle as their source text).
        """
        args = getattr(self, "_constructor_args", None)
        if args is None:
            raise TypeError(
                f"{type(self).__name__} cannot be pickled: set self._constructor_args to its "
                "__init__ arguments before calling Plant.__init__"
            )
        return (type(self), tuple(args))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, n={self.n}, m={self.m})"


def _to_autodiff(value, like):
    """Constant components (e.g. a literal 0 or 1) come back as floats: lift them."""
    if isinstance(value, (int, float, np.floating, np.integer)):
        return like * 0.0 + float(value)
    return value
