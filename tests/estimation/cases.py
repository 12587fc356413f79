"""The cases of the estimation and LQG-loop tests: linear plants with constant references, the
pendulum and cart-pole swing-ups (solved by collocation)."""

import dataclasses

import numpy as np

from systems.box import Box
from systems.plants import Plant
from systems.trajopt import CollocationOptions, solve_trajectory
from systems.trajopt.reference import Reference


def scalar_plant(a: float = 1.0) -> Plant:
    """x' = a x + u: the closed forms of the scalar Riccati equations."""
    return Plant("scalar_linear", lambda x, u: [a * x[0] + u[0]], ("x",), ("u",),
                 Box([-np.inf], [np.inf]))


def double_integrator() -> Plant:
    """q'' = u, unsaturated."""
    return Plant("double_integrator", lambda x, u: [x[1], u[0]], ("q", "v"), ("u",),
                 Box([-np.inf], [np.inf]))


def constant_reference(plant: Plant, duration: float) -> Reference:
    """x_ref = 0, u_ref = 0 on [0, duration] (an equilibrium of a linear plant)."""
    zeros = np.zeros((plant.n, 2))
    return Reference(np.array([0.0, duration]), zeros, zeros, np.zeros((plant.m, 2)),
                     goal=np.zeros(plant.n), plant_identity=plant.identity())


def swing_up(problem) -> Reference:
    problem = dataclasses.replace(problem, final_input=np.zeros(problem.m))
    reference = solve_trajectory(problem, CollocationOptions())
    assert reference.quality != "failed", reference.quality_detail
    return reference
