r"""Symbolic expressions as a plant's data: the common step of every Drake constructor.

``symbolic_model(x, u, f)`` takes vectors of ``pydrake.symbolic.Variable``
x (n states) and u (m inputs) and Expressions f (n) with x' = f(x, u), checks
them, compiles f into one Python function (:class:`CompiledVectorField`,
each common subexpression once) and returns a :class:`SymbolicModel`: that
function with the names and boxes, plain data from which
``Plant.from_symbolic`` (and ``from_multibody``, ``from_system``) builds the
Plant. This module never imports the Plant. Everything a Plant derives (the
SymbolicVectorSystem, the disturbed system, Jacobians, ``f_batch``, the
derived growth bound) then works as for a hand-written plant, and the plant
pickles as the compiled source text (Expressions do not pickle).

>>> from pydrake.symbolic import MakeVectorVariable, sin
>>> x, u = MakeVectorVariable(2, "x"), MakeVectorVariable(1, "u")
>>> model = symbolic_model(x, u, [x[1], -19.6 * sin(x[0]) - 0.4 * x[1] + 4 * u[0]],
...                        state_names=("theta", "theta_dot"), input_names=("torque",))
>>> model.f([0.0, 1.0], [0.5]).tolist()
[1.0, 1.6]
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.symbolic import Expression, Variable

from systems.box import Box
from systems.errors import (
    DimensionError,
    ParameterTypeError,
    PlantConversionError,
    UnsupportedExpressionError,
)
from systems.plants.compiled import CompiledVectorField
from systems.plants.expression_size import check_expression_size


@dataclass(frozen=True)
class SymbolicModel:
    """What a Drake constructor hands to ``Plant``: a compiled f with its names and boxes.

    The fields are the arguments of ``Plant(name, vector_field, state_names,
    input_names, input_box, state_box)``.
    """

    name: str
    vector_field: CompiledVectorField
    state_names: Sequence[str]
    input_names: Sequence[str]
    input_box: Box
    state_box: Box | None = None

    def f(self, x, u) -> np.ndarray:
        """f(x, u) at one point, as floats (what the constructors' self-checks compare)."""
        return np.array(list(self.vector_field(np.asarray(x, dtype=float),
                                               np.asarray(u, dtype=float))), dtype=float)


def _variables(value, name: str) -> list[Variable]:
    entries = list(np.asarray(value, dtype=object).reshape(-1)) if value is not None else []
    for k, entry in enumerate(entries):
        if not isinstance(entry, Variable):
            raise ParameterTypeError(
                f"from_symbolic: {name}[{k}] must be a pydrake.symbolic.Variable (make them with "
                f"MakeVectorVariable), got {entry!r} ({type(entry).__name__})")
    return entries


def _default_names(variables: list[Variable], prefix: str) -> tuple[str, ...]:
    names = tuple(v.get_name() for v in variables)
    if len(set(names)) == len(names):
        return names
    return tuple(f"{prefix}{k}" for k in range(len(variables)))


def symbolic_model(x, u, f, state_names=None, input_names=None, input_box: Box | None = None,
                   state_box: Box | None = None, name: str = "symbolic_plant") -> SymbolicModel:
    """The data of the plant x' = f(x, u), from Drake Variables and Expressions.

    Parameters
    ----------
    x, u : sequences of pydrake.symbolic.Variable
        States (n >= 1) and inputs (m >= 0), all distinct.
    f : sequence of Expression (or Variable, float), length n
        The vector field; it may contain only the variables of x and u.
    state_names, input_names : sequences of str, optional
        Default: the variables' names (or x0, x1, ... if those repeat).
    input_box : Box, optional
        Admissible inputs; default unbounded.
    state_box : Box, optional
        Default workspace (for abstractions and the growth bound).
    name : str
    """
    x_vars = _variables(x, "x")
    u_vars = _variables(u, "u")
    ids = [v.get_id() for v in x_vars + u_vars]
    if len(set(ids)) != len(ids):
        raise DimensionError("from_symbolic: x and u must be distinct variables; a variable "
                             "repeats")
    expressions = list(np.asarray(f, dtype=object).reshape(-1))
    if len(expressions) != len(x_vars):
        raise DimensionError(f"from_symbolic: f has {len(expressions)} components but x has "
                             f"{len(x_vars)} variables; give one derivative per state")
    for k, entry in enumerate(expressions):
        if not isinstance(entry, Expression | Variable | float | int | np.floating | np.integer):
            raise ParameterTypeError(f"from_symbolic: f[{k}] must be an Expression, got "
                                     f"{entry!r} ({type(entry).__name__})")
    check_expression_size(expressions, f"from_symbolic ({name})")
    try:
        compiled = CompiledVectorField.from_expressions(x_vars, u_vars, expressions)
    except UnsupportedExpressionError as error:
        raise UnsupportedExpressionError(f"from_symbolic ({name}): {error}",
                                         error.subexpression) from None
    m = len(u_vars)
    if input_box is None:
        input_box = Box(np.full(m, -np.inf), np.full(m, np.inf))
    return SymbolicModel(
        name=name,
        vector_field=compiled,
        state_names=state_names if state_names is not None else _default_names(x_vars, "x"),
        input_names=input_names if input_names is not None else _default_names(u_vars, "u"),
        input_box=input_box,
        state_box=state_box,
    )


def symbolic_vector_field(vector_field, x_vars, u_vars, name: str) -> np.ndarray:
    """f on Drake Expressions (``vector_field(x, u)`` on the Variables), checked.

    A vector field that raises here (a branch on x or u, a function numpy
    cannot apply to Expressions, a bug) raises PlantConversionError naming
    the plant and the original exception, chained to it; so does one whose
    Expressions hold a Variable other than x and u.
    """
    as_expressions = [np.array([Expression(v) for v in variables], dtype=object)
                      for variables in (x_vars, u_vars)]
    try:
        out = vector_field(*as_expressions)
        f_expr = np.array([c if isinstance(c, Expression) else Expression(c) for c in out])
    except DimensionError:
        raise
    except (Exception, SystemExit) as error:  # Drake reports some errors as SystemExit
        raise PlantConversionError(
            f"{name}: the vector field f(x, u) raised {described(error)} when "
            "evaluated on Drake symbolic Expressions (the Drake system, Jacobians and "
            "growth bound are derived from them); write f with arithmetic and np.sin, "
            "np.cos, np.exp... on x and u, without `if` on their values",
            source=name) from error
    known = {v.get_id() for v in (*x_vars, *u_vars)}
    foreign = sorted({v.get_name() for e in f_expr for v in e.GetVariables()
                      if v.get_id() not in known})
    if foreign:
        raise PlantConversionError(
            f"{name}: the vector field f(x, u) depends on the variables {foreign}, "
            "which are neither states nor inputs; make them numbers (parameters) or "
            "states", source=name)
    check_expression_size(f_expr, name)
    return f_expr


def described(error: BaseException) -> str:
    """"Type: first line of the message" of an exception, for messages that wrap it."""
    text = str(error).strip().splitlines()
    return f"{type(error).__name__}: {text[0] if text else '(no message)'}"
