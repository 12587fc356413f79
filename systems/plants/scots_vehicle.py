r"""SCOTS v0.2's vehicle example (``examples/vehicle/vehicle.cc``) as a Plant.

The kinematic bicycle with the steering angle as input, as SCOTS writes it:

.. math::

    \alpha = \arctan(\tan(u_2) / 2), \quad
    \dot x_1 = u_1 \frac{\cos(\alpha + x_3)}{\cos\alpha}, \quad
    \dot x_2 = u_1 \frac{\sin(\alpha + x_3)}{\cos\alpha}, \quad
    \dot x_3 = u_1 \tan(u_2),

state (x, y, heading) in X = [0, 10]^2 x [-3.5, 3.5], inputs (speed,
steering) in U = [-1, 1]^2. SCOTS's growth bound (its ``radius_post``)
r1' = r1 + c r3 tau, r2' = r2 + c r3 tau, r3' = r3 with
c = |u_1| sqrt(tan(u_2)^2 / 4 + 1) is exp(L tau) r for the nilpotent

.. math::

    L(u) = \begin{bmatrix} 0 & 0 & c \\ 0 & 0 & c \\ 0 & 0 & 0 \end{bmatrix},

and c = |u_1| / cos(alpha) bounds |D_3 f_1| and |D_3 f_2| everywhere
(eq. 4.1.16), so L holds on every state box.
"""

from __future__ import annotations

import numpy as np

from systems.box import Box
from systems.plants.plant import Plant

SCOTS_VEHICLE_OBSTACLES = np.array([
    [1.0, 1.2, 0.0, 9.0],
    [2.2, 2.4, 0.0, 5.0],
    [2.2, 2.4, 6.0, 10.0],
    [3.4, 3.6, 0.0, 9.0],
    [4.6, 4.8, 1.0, 10.0],
    [5.8, 6.0, 0.0, 6.0],
    [5.8, 6.0, 7.0, 10.0],
    [7.0, 7.2, 1.0, 10.0],
    [8.2, 8.4, 0.0, 8.5],
    [8.4, 9.3, 8.3, 8.5],
    [9.3, 10.0, 7.1, 7.3],
    [8.4, 9.3, 5.9, 6.1],
    [9.3, 10.0, 4.7, 4.9],
    [8.4, 9.3, 3.5, 3.7],
    [9.3, 10.0, 2.3, 2.5],
])
"""SCOTS's 15 obstacles, rows (x_lo, x_hi, y_lo, y_hi) (``H[15][4]`` in vehicle.cc)."""

SCOTS_VEHICLE_TARGET = Box([9.0, 0.0, -np.inf], [9.5, 0.5, np.inf])
"""SCOTS's target: cells inside [9, 9.5] x [0, 0.5] (any heading): vehicle.cc's
``9 <= x - eta/2, x + eta/2 <= 9.5, 0 <= y - eta/2, y + eta/2 <= 0.5`` on the centres."""


class ScotsVehicle(Plant):
    """SCOTS v0.2's vehicle (see module docstring); no parameters, as in vehicle.cc."""

    def __init__(self):
        self._constructor_args = ()

        def vector_field(x, u):
            alpha = np.arctan(np.tan(u[1]) / 2.0)
            return [u[0] * np.cos(alpha + x[2]) / np.cos(alpha),
                    u[0] * np.sin(alpha + x[2]) / np.cos(alpha),
                    u[0] * np.tan(u[1])]

        def growth_bound(u, box: Box) -> np.ndarray:
            c = abs(float(u[0])) * np.sqrt(np.tan(float(u[1])) ** 2 / 4.0 + 1.0)
            L = np.zeros((3, 3))
            L[0, 2] = L[1, 2] = c
            return L

        super().__init__(
            name="scots_vehicle",
            vector_field=vector_field,
            state_names=("x", "y", "heading"),
            input_names=("speed", "steering"),
            input_box=Box([-1.0, -1.0], [1.0, 1.0]),
            state_box=Box([0.0, 0.0, -3.5], [10.0, 10.0, 3.5]),
            growth_bound=growth_bound,
        )


def scots_obstacle_cells(grid) -> np.ndarray:
    """SCOTS's avoid set on a grid: centres within an obstacle inflated by eta/2 + 1e-10 (x, y)."""
    centers = grid.centers()
    c1 = grid.eta[0] / 2.0 + 1e-10
    c2 = grid.eta[1] / 2.0 + 1e-10
    mask = np.zeros(grid.num_cells, dtype=bool)
    for x_lo, x_hi, y_lo, y_hi in SCOTS_VEHICLE_OBSTACLES:
        mask |= ((x_lo - c1 <= centers[:, 0]) & (centers[:, 0] <= x_hi + c1)
                 & (y_lo - c2 <= centers[:, 1]) & (centers[:, 1] <= y_hi + c2))
    return mask
