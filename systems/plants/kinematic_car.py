r"""The kinematic car with speed and steering as states (5 states, 2 inputs):
x' = v cos(theta), y' = v sin(theta), theta' = v tan(delta) / l, v' = a, delta' = omega,
|a| <= 1, |omega| <= 0.5, on X = [0, 12] x [0, 4] x [-0.6, 0.6] x [0, 0.6] x [-0.3, 0.3].

No L(u) is written: the abstraction derives it by interval arithmetic on the symbolic Jacobian.
"""

from __future__ import annotations

import numpy as np

from systems.box import Box
from systems.plants.plant import Plant
from systems.validation import positive_real

CAR_LENGTH = 2.0
"""l (m)."""


def kinematic_car(length: float = CAR_LENGTH) -> Plant:
    """The 5-D car (module docstring) of wheelbase ``length`` (finite, > 0, m)."""
    length = positive_real(length, "kinematic_car length", fix="give a finite wheelbase in m")

    def vector_field(x, u):
        return [x[3] * np.cos(x[2]), x[3] * np.sin(x[2]), x[3] * np.tan(x[4]) / length,
                u[0], u[1]]

    return Plant("kinematic_car_5d", vector_field, ("x", "y", "theta", "v", "delta"),
                 ("a", "omega"), Box([-1.0, -0.5], [1.0, 0.5]),
                 state_box=Box([0.0, 0.0, -0.6, 0.0, -0.3], [12.0, 4.0, 0.6, 0.6, 0.3]))
