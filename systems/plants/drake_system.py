r"""A plant from any Drake System that converts to symbolic.

``system_model(system)`` converts ``system`` with ``ToSymbolic()``, sets
its continuous state to variables x and its one vector input port (if any)
to variables u, and reads x' = f(x, u) from ``EvalTimeDerivatives``; the
parameters are those of ``context`` (a context of ``system``, e.g. with the
paper's pendulum parameters) or the defaults. Then
:func:`~systems.plants.symbolic.symbolic_model` compiles f, which is
compared with the original system's own time derivatives at
``SELF_CHECK_POINTS`` seeded random points; ``Plant.from_system`` builds the
Plant from the returned :class:`~systems.plants.symbolic.SymbolicModel`.

Works for ``pydrake.examples`` ``PendulumPlant``, ``AcrobotPlant``,
``QuadrotorPlant`` (12 states, 4 inputs) and ``VanDerPolOscillator`` (no input
port: an autonomous plant, m = 0). Refused with
:class:`~systems.errors.PlantConversionError` naming the system: a system
without symbolic support (a Python LeafSystem), with discrete or abstract
state, with more than one input port, whose dynamics depend on time, or a
MultibodyPlant (use ``Plant.from_multibody``).
"""

from __future__ import annotations

import logging

import numpy as np
import pydrake.symbolic as sym
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Context, PortDataType, System

from systems.box import Box
from systems.errors import PlantConversionError, UnsupportedExpressionError
from systems.plants.symbolic import SymbolicModel, symbolic_model

_log = logging.getLogger(__name__)

SELF_CHECK_POINTS = 5
SELF_CHECK_TOLERANCE = 1e-9
"""Relative agreement required between our f and the system's EvalTimeDerivatives."""


def _label(system) -> str:
    name = system.get_name()
    return f"{type(system).__name__} {name!r}" if name else type(system).__name__


def _check_structure(system: System, label: str) -> None:
    if isinstance(system, MultibodyPlant):
        raise PlantConversionError(f"{label}: a MultibodyPlant's symbolic EvalTimeDerivatives "
                                   "fails; use Plant.from_multibody(plant)", label)
    context = system.CreateDefaultContext()
    if context.num_discrete_state_groups() or context.num_abstract_states():
        raise PlantConversionError(f"{label}: has discrete or abstract state; a Plant is a "
                                   "continuous-time x' = f(x, u)", label)
    if context.num_continuous_states() == 0:
        raise PlantConversionError(f"{label}: has no continuous state", label)
    ports = [system.get_input_port(k) for k in range(system.num_input_ports())]
    if len(ports) > 1:
        names = [p.get_name() for p in ports]
        raise PlantConversionError(f"{label}: has {len(ports)} input ports {names}; a Plant has "
                                   "one vector input u: export a single input in a Diagram",
                                   label)
    if ports and ports[0].get_data_type() != PortDataType.kVectorValued:
        raise PlantConversionError(f"{label}: its input port is not vector-valued", label)


def system_dynamics(system: System, context: Context | None, label: str):
    """(x variables, u variables, f Expressions) of a symbolic-convertible system."""
    _check_structure(system, label)
    try:
        symbolic = system.ToSymbolic()
    except (RuntimeError, SystemExit) as error:
        raise PlantConversionError(
            f"{label} does not convert to symbolic ({error}); write its dynamics as "
            "Expressions and use Plant.from_symbolic", label) from None
    symbolic_context = symbolic.CreateDefaultContext()
    if context is not None:
        if not isinstance(context, Context) or (context.num_continuous_states()
                                                != symbolic_context.num_continuous_states()):
            raise PlantConversionError(f"{label}: context must be a Context of this system "
                                       f"(from system.CreateDefaultContext()), got {context!r}",
                                       label)
        symbolic_context.SetTimeStateAndParametersFrom(context)
    n = symbolic_context.num_continuous_states()
    m = system.get_input_port(0).size() if system.num_input_ports() else 0
    x, u = sym.MakeVectorVariable(n, "x"), sym.MakeVectorVariable(m, "u")
    time = sym.Variable("t")
    symbolic_context.SetTime(sym.Expression(time))
    symbolic_context.SetContinuousState(x)
    if m:
        symbolic.get_input_port(0).FixValue(symbolic_context, u)
    try:
        f = symbolic.EvalTimeDerivatives(symbolic_context).CopyToVector()
    except (RuntimeError, SystemExit) as error:
        raise PlantConversionError(f"{label}: its symbolic time derivatives failed ({error})",
                                   label) from None
    if any(time.get_id() in {v.get_id() for v in e.GetVariables()} for e in f):
        raise PlantConversionError(f"{label}: its dynamics depend on time; a Plant is "
                                   "time-invariant", label)
    return x, u, f


def system_model(system, context=None, name: str | None = None,
                 input_box: Box | None = None, state_box: Box | None = None,
                 state_names=None, input_names=None) -> SymbolicModel:
    """The plant data of a Drake System (see module docstring).

    Parameters
    ----------
    system : pydrake.systems.framework.System
    context : Context, optional
        A context of ``system`` whose parameters to use (default parameters otherwise).
    name : str, optional
        Default: the system's name, else its class name.
    input_box, state_box : Box, optional
        Default: unbounded inputs, no state box.
    state_names, input_names : sequences of str, optional
        Default: x0, x1, ... and the input port's name (with _0, _1, ... if m > 1).
    """
    if not isinstance(system, System):
        raise PlantConversionError(f"from_system: system must be a Drake System, got "
                                   f"{system!r} ({type(system).__name__})", repr(system))
    label = _label(system)
    x, u, f = system_dynamics(system, context, label)
    n, m = len(x), len(u)
    port = system.get_input_port(0).get_name() if m else ""
    default_inputs = (port,) if m == 1 else tuple(f"{port}_{j}" for j in range(m))
    try:
        model = symbolic_model(
            x, u, f, name=name or system.get_name() or type(system).__name__,
            state_names=state_names if state_names is not None else tuple(f"x{i}"
                                                                          for i in range(n)),
            input_names=input_names if input_names is not None else default_inputs,
            input_box=input_box, state_box=state_box)
    except UnsupportedExpressionError as error:
        raise PlantConversionError(f"{label}: {error}", label) from None
    self_check(model, system, context, label)
    _log.info("from_system %s: n = %d, m = %d", label, n, m)
    return model


def self_check(model: SymbolicModel, system: System, context, label: str) -> None:
    """Our f against the system's own EvalTimeDerivatives at seeded random points."""
    rng = np.random.default_rng(0)
    numeric = system.CreateDefaultContext()
    if context is not None:
        numeric.SetTimeStateAndParametersFrom(context)
    for _ in range(SELF_CHECK_POINTS):
        x = rng.uniform(-1.0, 1.0, len(model.state_names))
        u = rng.uniform(-1.0, 1.0, len(model.input_names))
        numeric.SetContinuousState(x)
        if len(u):
            system.get_input_port(0).FixValue(numeric, u)
        expected = system.EvalTimeDerivatives(numeric).CopyToVector()
        if not np.all(np.isfinite(expected)):
            continue  # outside the system's domain: nothing to compare
        with np.errstate(all="ignore"):
            error = np.max(np.abs(model.f(x, u) - expected) / (1.0 + np.abs(expected)))
        if not error <= SELF_CHECK_TOLERANCE:
            raise PlantConversionError(f"{label}: the symbolic dynamics disagree with the "
                                       f"system's by {error:.2e} at x = {x.tolist()}, u = "
                                       f"{u.tolist()}", label)
