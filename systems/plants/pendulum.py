"""The simple pendulum of the paper, eq. (2.3.1) and Table 2.1."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from systems.box import Box
from systems.plants.arguments import limit
from systems.plants.interval import max_abs_cos
from systems.plants.plant import Plant
from systems.validation import instance_of, nonnegative_real, positive_real

_UNITS = {"mass": "kg", "length": "m", "damping": "N m s", "gravity": "m/s^2"}


@dataclass(frozen=True)
class PendulumParameters:
    """Table 2.1: m = 1 kg, l = 0.5 m, b = 0.1, g = 9.8 m/s^2; I = m l^2.

    mass, length and gravity must be finite and > 0, damping finite and >= 0
    (ParameterError naming the field otherwise); each is stored as a float.
    """

    mass: float = 1.0
    length: float = 0.5
    damping: float = 0.1
    gravity: float = 9.8

    def __post_init__(self):
        for name, unit in _UNITS.items():
            check = nonnegative_real if name == "damping" else positive_real
            object.__setattr__(self, name, check(getattr(self, name),
                                                 f"PendulumParameters.{name}",
                                                 fix=f"give a physical value in {unit}"))

    @property
    def inertia(self) -> float:
        return self.mass * self.length**2


class Pendulum(Plant):
    r"""Simple pendulum, eq. (2.3.1):

    .. math::

        \dot x_1 = x_2, \qquad
        \dot x_2 = -\frac{m g l}{I}\sin x_1 - \frac{b}{I} x_2 + \frac{1}{I} u,
        \qquad I = m l^2,

    x_1 the angle from the downward vertical (pi is upright), x_2 the angular
    velocity, u the torque with |u| <= ``input_limit`` (5 in the paper).

    Growth bound over a state box (eq. 4.1.16; the paper's eq. 4.3.1 takes the
    worst case |cos x_1| = 1):

    .. math::

        L(u) = \begin{bmatrix} 0 & 1 \\ \frac{mgl}{I}\max_{x_1}|\cos x_1|
        & -\frac{b}{I} \end{bmatrix}.
    """

    def __init__(self, parameters: PendulumParameters | None = None, input_limit: float = 5.0):
        p = parameters if parameters is not None else PendulumParameters()
        instance_of(p, "Pendulum parameters", PendulumParameters)
        input_limit = limit(input_limit, "Pendulum input_limit", "N m")
        self.parameters = p
        self._constructor_args = (p, input_limit)
        gain = p.mass * p.gravity * p.length / p.inertia
        friction = p.damping / p.inertia
        inv_inertia = 1.0 / p.inertia

        def vector_field(x, u):
            return [x[1], -gain * np.sin(x[0]) - friction * x[1] + inv_inertia * u[0]]

        def growth_bound(u, box: Box) -> np.ndarray:
            # |D_1 f_2| = gain |cos x_1|, largest over the box's x_1 interval.
            coupling = gain * max_abs_cos(box.lower[0], box.upper[0])
            return np.array([[0.0, 1.0], [coupling, -friction]])

        super().__init__(
            name="pendulum",
            vector_field=vector_field,
            state_names=("theta", "theta_dot"),
            input_names=("torque",),
            input_box=Box([-input_limit], [input_limit]),
            growth_bound=growth_bound,
        )

