"""Plants as Drake LeafSystems, each defined once by its vector field (see plant.py).

``plant`` (the Plant), the paper's plants (``pendulum``, ``nonlinear3d``,
``unicycle``) and SCOTS's ``scots_vehicle``; plants from Drake: ``symbolic``
(``Plant.from_symbolic``), ``multibody`` (``Plant.from_multibody``, with
``trigonometric`` normal forms), its numeric route (``multibody_load``,
``multibody_field``: any MultibodyPlant evaluated by Drake), ``drake_system``
(``Plant.from_system``); ``expression_size`` (the symbolic route's size guard);
``models`` (the model files the toolkit ships);
``expression_graph`` and ``compiled`` (Expressions walked once and compiled to
one vectorized function); ``interval``, ``interval_program``,
``derived_growth_bound`` and ``growth_bound_check`` (L(u) by interval
arithmetic, and the hand-written one checked against it).
"""

from systems.plants.arguments import parameters_from_mapping
from systems.plants.nonlinear3d import Nonlinear3D
from systems.plants.pendulum import Pendulum, PendulumParameters
from systems.plants.plant import Plant
from systems.plants.unicycle import Unicycle

__all__ = [
    "Nonlinear3D",
    "Pendulum",
    "PendulumParameters",
    "Plant",
    "Unicycle",
    "parameters_from_mapping",
]
