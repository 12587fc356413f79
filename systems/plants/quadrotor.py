"""Drake's ``QuadrotorPlant`` (12 states, 4 rotor forces) as a Plant.

State (x, y, z, roll, pitch, yaw) and their rates, inputs the four propeller
forces F_i; the model has no input limits: 0 <= F_i <= ``force_limit`` N is a parameter.
"""

from __future__ import annotations

from pydrake.examples import QuadrotorPlant

from systems.box import Box
from systems.plants.arguments import limit
from systems.plants.plant import Plant

STATE_NAMES = ("x", "y", "z", "roll", "pitch", "yaw", "x_dot", "y_dot", "z_dot",
               "roll_dot", "pitch_dot", "yaw_dot")


def quadrotor(force_limit: float = 4.0) -> Plant:
    """``QuadrotorPlant()`` with 0 <= F_i <= ``force_limit``."""
    force_limit = limit(force_limit, "quadrotor force_limit", "N")
    return Plant.from_system(QuadrotorPlant(), name="quadrotor", state_names=STATE_NAMES,
                             input_box=Box([0.0] * 4, [force_limit] * 4))


def quadrotor_hover_force() -> float:
    """The hover force per rotor, m g / 4 (N)."""
    system = QuadrotorPlant()
    return system.m() * system.g() / 4.0
