"""The three-dimensional nonlinear system of the paper, eq. (2.3.2)."""

from __future__ import annotations

import numpy as np

from systems.box import Box
from systems.plants.arguments import limit
from systems.plants.interval import max_abs_cos, max_exp
from systems.plants.plant import Plant


class Nonlinear3D(Plant):
    r"""Three-state, one-input nonlinear system, eq. (2.3.2):

    .. math::

        \dot x_1 = -\cos u + \sin x_3 + 1, \qquad
        \dot x_2 = \sin u + \sin x_1, \qquad
        \dot x_3 = e^{x_2} + u - 1.

    (0, 0, 0) with u = 0 is an equilibrium. The paper bounds no input here;
    the studies use |u| <= ``input_limit`` = 5, the pendulum's bound.

    Growth bound over a state box (eq. 4.1.16): the only non-zero partials in
    x are D_3 f_1 = cos x_3, D_1 f_2 = cos x_1, D_2 f_3 = exp(x_2), so

    .. math::

        L = \begin{bmatrix} 0 & 0 & \max|\cos x_3| \\ \max|\cos x_1| & 0 & 0
        \\ 0 & \max e^{x_2} & 0 \end{bmatrix}.
    """

    def __init__(self, input_limit: float = 5.0):
        input_limit = limit(input_limit, "Nonlinear3D input_limit", "units of u")
        self._constructor_args = (input_limit,)

        def vector_field(x, u):
            return [
                -np.cos(u[0]) + np.sin(x[2]) + 1.0,
                np.sin(u[0]) + np.sin(x[0]),
                np.exp(x[1]) + u[0] - 1.0,
            ]

        def growth_bound(u, box: Box) -> np.ndarray:
            lo, hi = box.lower, box.upper
            L = np.zeros((3, 3))
            L[0, 2] = max_abs_cos(lo[2], hi[2])
            L[1, 0] = max_abs_cos(lo[0], hi[0])
            L[2, 1] = max_exp(lo[1], hi[1])
            return L

        super().__init__(
            name="nonlinear3d",
            vector_field=vector_field,
            state_names=("x1", "x2", "x3"),
            input_names=("u",),
            input_box=Box([-input_limit], [input_limit]),
            growth_bound=growth_bound,
        )
