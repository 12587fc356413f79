"""The kinematic unicycle of the paper, eq. (4.3.4)."""

from __future__ import annotations

import numpy as np

from systems.box import Box
from systems.plants.arguments import limit
from systems.plants.interval import max_abs_cos, max_abs_sin
from systems.plants.plant import Plant


class Unicycle(Plant):
    r"""Kinematic unicycle, eq. (4.3.4):

    .. math::

        \dot x_1 = v\cos\theta, \qquad \dot x_2 = v\sin\theta, \qquad \dot\theta = \omega,

    position (x_1, x_2), heading theta; inputs the speed v and the turn rate
    omega, each in [-``input_limit``, ``input_limit``] (2.4 in the paper).

    Growth bound over a state box (eq. 4.1.16): D_theta f_1 = -v sin theta,
    D_theta f_2 = v cos theta, all other partials in x vanish:

    .. math::

        L(v, \omega) = \begin{bmatrix} 0 & 0 & |v|\max|\sin\theta| \\
        0 & 0 & |v|\max|\cos\theta| \\ 0 & 0 & 0 \end{bmatrix}.
    """

    def __init__(self, input_limit: float = 2.4):
        input_limit = limit(input_limit, "Unicycle input_limit", "m/s and rad/s")
        self._constructor_args = (input_limit,)

        def vector_field(x, u):
            return [u[0] * np.cos(x[2]), u[0] * np.sin(x[2]), u[1]]

        def growth_bound(u, box: Box) -> np.ndarray:
            speed = abs(float(u[0]))
            L = np.zeros((3, 3))
            L[0, 2] = speed * max_abs_sin(box.lower[2], box.upper[2])
            L[1, 2] = speed * max_abs_cos(box.lower[2], box.upper[2])
            return L

        super().__init__(
            name="unicycle",
            vector_field=vector_field,
            state_names=("x1", "x2", "theta"),
            input_names=("v", "omega"),
            input_box=Box([-input_limit] * 2, [input_limit] * 2),
            growth_bound=growth_bound,
        )
