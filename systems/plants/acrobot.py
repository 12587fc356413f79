"""The acrobot twice: Drake's ``AcrobotPlant`` (``Plant.from_system``) and ``Acrobot.urdf``
(``Plant.from_multibody``); the same dynamics (Drake's defaults equal the URDF's parameters).

State (theta1, theta2, theta1_dot, theta2_dot), input the elbow torque tau. Neither model
limits the torque: |tau| <= ``torque_limit`` N m is a parameter (the plant's input box).
"""

from __future__ import annotations

from pydrake.examples import AcrobotPlant

from systems.box import Box
from systems.plants.arguments import limit
from systems.plants.plant import Plant

ACROBOT_URL = "package://drake/examples/acrobot/Acrobot.urdf"
STATE_NAMES = ("theta1", "theta2", "theta1_dot", "theta2_dot")


def acrobot_system(torque_limit: float = 20.0) -> Plant:
    """Drake's ``AcrobotPlant`` with |tau| <= ``torque_limit``."""
    torque_limit = limit(torque_limit, "acrobot_system torque_limit", "N m")
    return Plant.from_system(AcrobotPlant(), name="acrobot_system",
                             input_box=Box([-torque_limit], [torque_limit]),
                             state_names=STATE_NAMES, input_names=("tau",))


def acrobot_urdf(torque_limit: float = 20.0) -> Plant:
    """Drake's ``Acrobot.urdf`` with |tau| <= ``torque_limit``."""
    torque_limit = limit(torque_limit, "acrobot_urdf torque_limit", "N m")
    return Plant.from_multibody(ACROBOT_URL, name="acrobot_urdf",
                                input_box=Box([-torque_limit], [torque_limit]),
                                state_names=STATE_NAMES, input_names=("tau",))
