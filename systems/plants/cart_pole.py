r"""The cart-pole, twice: the textbook equations as a symbolic Plant, and Drake's ``cart_pole.sdf``.

Both use theta = 0 hanging down, s = sin theta, c = cos theta, state
(p, theta, p_dot, theta_dot) and the force F on the cart as input:

.. math::

    \ddot p = \frac{F + m_p s (l \dot\theta^2 + g c)}{m_c + m_p s^2},\qquad
    \ddot\theta = \frac{-F c - m_p l \dot\theta^2 c s - (m_c + m_p) g s}
                        {l (m_c + m_p s^2)}.

``cartpole`` is these equations with m_c = 1 kg, m_p = 0.1 kg, l = 0.5 m;
``cart_pole_sdf`` is ``Plant.from_multibody`` of Drake's ``cart_pole.sdf``
(m_c = 10 kg, m_p = 1 kg at l = 0.5 m, :data:`SDF_PARAMETERS`), whose actuator
has no effort limit, so |F| <= ``force_limit`` is a parameter (the plant's input box).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from systems.box import Box
from systems.errors import ParameterError, ParameterTypeError
from systems.plants.arguments import limit
from systems.plants.plant import Plant
from systems.validation import positive_real

CART_POLE_URL = "package://drake/examples/multibody/cart_pole/cart_pole.sdf"
SDF_PARAMETERS = {"m_cart": 10.0, "m_pole": 1.0, "length": 0.5, "gravity": 9.81}
"""What cart_pole.sdf holds (the pole's mass sits at its tip, l = 0.5 m from the pin)."""

TEXTBOOK_PARAMETERS = {"m_cart": 1.0, "m_pole": 0.1, "length": 0.5, "gravity": 9.81}
"""The parameters of :func:`cartpole` (kg, kg, m, m/s^2)."""

STATE_NAMES = ("p", "theta", "p_dot", "theta_dot")

_UNITS = {"m_cart": "kg", "m_pole": "kg", "length": "m", "gravity": "m/s^2"}


def check_cart_pole_parameters(parameters: Mapping[str, float]) -> dict[str, float]:
    """``parameters`` as floats if they hold exactly m_cart, m_pole, length and gravity, each
    finite and > 0; else a ParameterError naming the entry."""
    if not isinstance(parameters, Mapping):
        raise ParameterTypeError(f"cart-pole parameters must be a mapping with keys "
                                 f"{sorted(_UNITS)}, got {type(parameters).__name__}")
    if set(parameters) != set(_UNITS):
        raise ParameterError(f"cart-pole parameters must have the keys {sorted(_UNITS)}, got "
                             f"{sorted(map(str, parameters))}")
    return {name: positive_real(parameters[name], f"cart-pole parameters[{name!r}]",
                                fix=f"give a physical value in {unit}")
            for name, unit in _UNITS.items()}


def cart_pole_vector_field(x, u, parameters: Mapping[str, float] = TEXTBOOK_PARAMETERS):
    """The textbook equations (module docstring) with ``parameters``; any scalar type.

    ``parameters`` other than the shipped :data:`TEXTBOOK_PARAMETERS` and
    :data:`SDF_PARAMETERS` are checked on every call (:func:`check_cart_pole_parameters`).
    """
    if parameters is not TEXTBOOK_PARAMETERS and parameters is not SDF_PARAMETERS:
        parameters = check_cart_pole_parameters(parameters)
    m_c, m_p = parameters["m_cart"], parameters["m_pole"]
    l, g = parameters["length"], parameters["gravity"]
    s, c = np.sin(x[1]), np.cos(x[1])
    denominator = m_c + m_p * s * s
    pdd = (u[0] + m_p * s * (l * x[3] * x[3] + g * c)) / denominator
    thdd = (-u[0] * c - m_p * l * x[3] * x[3] * c * s - (m_c + m_p) * g * s) / (l * denominator)
    return [x[2], x[3], pdd, thdd]


def textbook_vector_field(x, u):
    """:func:`cart_pole_vector_field` with :data:`TEXTBOOK_PARAMETERS`."""
    return cart_pole_vector_field(x, u, TEXTBOOK_PARAMETERS)


def cartpole(force_limit: float = 10.0) -> Plant:
    """The textbook cart-pole with :data:`TEXTBOOK_PARAMETERS`, |F| <= ``force_limit`` N."""
    force_limit = limit(force_limit, "cartpole force_limit", "N")
    return Plant(name="cartpole", vector_field=textbook_vector_field,
                 state_names=("p", "theta", "pdot", "thetadot"), input_names=("F",),
                 input_box=Box([-force_limit], [force_limit]))


def cart_pole_sdf(force_limit: float = 80.0) -> Plant:
    """``cart_pole.sdf`` as a Plant, |F| <= ``force_limit`` N imposed (the SDF has no limit)."""
    force_limit = limit(force_limit, "cart_pole_sdf force_limit", "N")
    return Plant.from_multibody(CART_POLE_URL, name="cart_pole_sdf",
                                input_box=Box([-force_limit], [force_limit]),
                                state_names=STATE_NAMES, input_names=("F",))
