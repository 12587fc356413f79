r"""The Goddard rocket (the paper's wish list; Bryson's, and COPS problem 10): a vertical ascent
with drag and mass flow, in the normalized units of the COPS benchmark.

State (h, v, m): altitude, speed, mass; input the thrust T in [0, T_max]:

.. math::

    \dot h = v, \qquad
    \dot v = \frac{T - D(h, v)}{m} - g(h), \qquad
    \dot m = -\frac{T}{c},

with the drag :math:`D = D_c v^2 e^{-h_c (h - h_0)/h_0}` and the gravity
:math:`g = g_0 (h_0 / h)^2`. Constants (dimensionless): h_0 = m_0 = g_0 = 1, v_0 = 0,
T_max = 3.5 g_0 m_0, c = 0.5 sqrt(g_0 h_0), D_c = 0.5 v_c m_0 / g_0 with v_c = 620,
h_c = 500, and the dry mass m_f = 0.6 m_0. The classic problem: from (h_0, v_0, m_0),
maximize h(t_f) with t_f free and m(t_f) >= m_f; COPS reports h(t_f) = 1.01283 (a
bang-singular-bang thrust). :func:`goddard_problem` states it as a TrajectoryProblem.
"""

from __future__ import annotations

import numpy as np

from systems.box import Box
from systems.plants.arguments import limit
from systems.plants.plant import Plant

H0, V0, M0, G0 = 1.0, 0.0, 1.0, 1.0
T_C, H_C, V_C, M_C = 3.5, 500.0, 620.0, 0.6
EXHAUST_SPEED = 0.5 * np.sqrt(G0 * H0)
DRAG_COEFFICIENT = 0.5 * V_C * M0 / G0
DRY_MASS = M_C * M0
MAX_THRUST = T_C * G0 * M0
COPS_ALTITUDE = 1.01283
"""The optimal final altitude COPS 3.0 reports for this problem (its Table 10.2)."""
STATE_NAMES = ("h", "v", "m")


def goddard_vector_field(x, u):
    """f(x, u) of the module docstring (floats, arrays, AutoDiffXd, Expressions)."""
    h, v, m = x[0], x[1], x[2]
    drag = DRAG_COEFFICIENT * v * v * np.exp(-H_C * (h - H0) / H0)
    gravity = G0 * (H0 / h) ** 2
    return [v, (u[0] - drag) / m - gravity, -u[0] / EXHAUST_SPEED]


def goddard_rocket(max_thrust: float = MAX_THRUST) -> Plant:
    """The rocket with 0 <= T <= ``max_thrust`` (default T_max = 3.5), on the state box
    h in [1, 1.5], v in [0, 1], m in [m_f, m_0]."""
    max_thrust = limit(max_thrust, "goddard_rocket max_thrust", "(normalized thrust)")
    return Plant("goddard_rocket", goddard_vector_field, STATE_NAMES, ("T",),
                 Box([0.0], [max_thrust]),
                 state_box=Box([H0, 0.0, DRY_MASS], [1.5, 1.0, M0]))
