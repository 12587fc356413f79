"""Every plant the toolkit ships, by its unique name.

:data:`PLANTS` maps each name to the constructor of that one model; a
constructor's keyword arguments are the model's limits (input bounds and
the like), so a name never stands for two models. ``make_plant(name,
**limits)`` builds one. The paper's plants (pendulum, 3-state system,
unicycle), SCOTS's vehicle, the cart-pole twice (textbook equations;
Drake's ``cart_pole.sdf``), Drake's acrobot twice (``AcrobotPlant``,
``Acrobot.urdf``), Drake's quadrotor, a 4-D double integrator with drag,
a 5-D kinematic car and the Goddard rocket.
"""

from __future__ import annotations

from collections.abc import Callable

from systems.errors import ParameterError
from systems.plants.acrobot import acrobot_system, acrobot_urdf
from systems.plants.cart_pole import cart_pole_sdf, cartpole
from systems.plants.double_integrator_drag import double_integrator_drag
from systems.plants.goddard import goddard_rocket
from systems.plants.kinematic_car import kinematic_car
from systems.plants.nonlinear3d import Nonlinear3D
from systems.plants.pendulum import Pendulum
from systems.plants.plant import Plant
from systems.plants.quadrotor import quadrotor
from systems.plants.scots_vehicle import ScotsVehicle
from systems.plants.unicycle import Unicycle

PLANTS: dict[str, Callable[..., Plant]] = {
    "pendulum": Pendulum,
    "nonlinear3d": Nonlinear3D,
    "unicycle": Unicycle,
    "scots_vehicle": ScotsVehicle,
    "cartpole": cartpole,
    "cart_pole_sdf": cart_pole_sdf,
    "acrobot_system": acrobot_system,
    "acrobot_urdf": acrobot_urdf,
    "quadrotor": quadrotor,
    "double_integrator_drag": double_integrator_drag,
    "kinematic_car_5d": kinematic_car,
    "goddard_rocket": goddard_rocket,
}
"""Name -> constructor; the name is the built plant's ``Plant.name``."""


def make_plant(name: str, **limits) -> Plant:
    """The plant ``name`` of :data:`PLANTS`, its limits given as keyword arguments."""
    if name not in PLANTS:
        raise ParameterError(f"unknown plant {name!r}; valid names are {sorted(PLANTS)}")
    return PLANTS[name](**limits)
