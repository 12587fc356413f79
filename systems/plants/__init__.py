"""Plants as Drake LeafSystems, each defined once by its vector field (see plant.py)."""

from systems.plants.nonlinear3d import Nonlinear3D
from systems.plants.pendulum import Pendulum, PendulumParameters
from systems.plants.plant import Plant, parameters_from_mapping
from systems.plants.unicycle import Unicycle

__all__ = [
    "Nonlinear3D",
    "Pendulum",
    "PendulumParameters",
    "Plant",
    "Unicycle",
    "parameters_from_mapping",
]
