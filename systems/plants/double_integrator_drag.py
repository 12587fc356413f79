r"""A double integrator in the plane with linear drag on each velocity (4 states, 2 inputs):
p' = v, v' = -c v + a, |a_i| <= 1, on X = [0, 10]^2 x [-1, 1]^2.

Its L(u) is the Jacobian itself (constant): L = [[0, I], [0, -c I]].
"""

from __future__ import annotations

import numpy as np

from systems.box import Box
from systems.plants.plant import Plant
from systems.validation import nonnegative_real

DRAG = 0.5
"""c, 1/s."""


def double_integrator_drag(drag: float = DRAG) -> Plant:
    """The 4-D plant (module docstring) with drag ``drag`` (finite, >= 0, 1/s) and its exact
    L(u)."""
    drag = nonnegative_real(drag, "double_integrator_drag drag",
                            fix="give a finite drag coefficient >= 0 in 1/s")

    def vector_field(x, u):
        return [x[2], x[3], -drag * x[2] + u[0], -drag * x[3] + u[1]]

    def growth_bound(u, box):
        L = np.zeros((4, 4))
        L[0, 2] = L[1, 3] = 1.0
        L[2, 2] = L[3, 3] = -drag
        return L

    return Plant("double_integrator_drag", vector_field, ("px", "py", "vx", "vy"),
                 ("ax", "ay"), Box([-1.0, -1.0], [1.0, 1.0]),
                 state_box=Box([0.0, 0.0, -1.0, -1.0], [10.0, 10.0, 1.0, 1.0]),
                 growth_bound=growth_bound)
