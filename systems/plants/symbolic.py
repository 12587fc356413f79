r"""A plant from symbolic expressions: the common entry of every Drake constructor.

``plant_from_symbolic(x, u, f)`` takes vectors of ``pydrake.symbolic.Variable``
x (n states) and u (m inputs) and Expressions f (n) with x' = f(x, u), checks
them, compiles f into one Python function (:class:`CompiledVectorField`,
each common subexpression once) and returns a :class:`Plant` with that
function as its vector field. Everything a Plant derives (the
SymbolicVectorSystem, the disturbed system, Jacobians, ``f_batch``, the
derived growth bound) then works as for a hand-written plant, and the plant
pickles as the compiled source text (Expressions do not pickle).

>>> from pydrake.symbolic import MakeVectorVariable, sin
>>> x, u = MakeVectorVariable(2, "x"), MakeVectorVariable(1, "u")
>>> plant = plant_from_symbolic(x, u, [x[1], -19.6 * sin(x[0]) - 0.4 * x[1] + 4 * u[0]],
...                             state_names=("theta", "theta_dot"), input_names=("torque",))
>>> plant.f([0.0, 1.0], [0.5]).tolist()
[1.0, 1.6]
"""

from __future__ import annotations

import numpy as np
from pydrake.symbolic import Expression, Variable

from systems.box import Box
from systems.errors import DimensionError, ParameterTypeError, UnsupportedExpressionError
from systems.plants.compiled import CompiledVectorField
from systems.plants.plant import Plant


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


def plant_from_symbolic(x, u, f, state_names=None, input_names=None, input_box: Box | None = None,
                        state_box: Box | None = None, name: str = "symbolic_plant") -> Plant:
    """The Plant x' = f(x, u) from Drake Variables and Expressions.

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
    try:
        compiled = CompiledVectorField.from_expressions(x_vars, u_vars, expressions)
    except UnsupportedExpressionError as error:
        raise UnsupportedExpressionError(f"from_symbolic ({name}): {error}",
                                         error.subexpression) from None
    m = len(u_vars)
    if input_box is None:
        input_box = Box(np.full(m, -np.inf), np.full(m, np.inf))
    return Plant(
        name=name,
        vector_field=compiled,
        state_names=state_names if state_names is not None else _default_names(x_vars, "x"),
        input_names=input_names if input_names is not None else _default_names(u_vars, "u"),
        input_box=input_box,
        state_box=state_box,
    )
