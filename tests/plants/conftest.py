"""Shared test material: a zoo of smooth expressions and small multibody models as URDF text."""

import numpy as np
import pydrake.symbolic as sym
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant


def zoo(x, u):
    """Every function the evaluator and the interval bound support, on x (3) and u (2).

    Arguments stay inside each function's domain for x in [-1, 1]^3 and u in [-1, 1]^2
    (log, sqrt of 2 + ..., asin of a value in [-0.5, 0.5], tan away from its poles).
    """
    s = sym.sin(x[0])
    return {
        "polynomial": 3.0 + 2.0 * x[0] - 4.0 * x[0] * x[1] + x[2] ** 3 - 0.5 * u[0],
        "trigonometric": s * sym.cos(x[1]) + sym.tan(0.5 * x[2]) + s ** 2 * u[1],
        "exponential": sym.exp(x[0] - x[1]) * sym.log(2.0 + x[2]) + sym.sqrt(2.0 + u[0]),
        "powers": (2.0 + x[0]) ** 2.5 + (1.5 + x[1]) ** -2 + (3.0 + x[2]) ** (1.0 + 0.2 * x[0]),
        "division": (x[0] + u[0]) / (2.0 + sym.cos(x[1])) - x[2] / (1.5 + x[0] * x[1]),
        "hyperbolic": sym.tanh(2.0 * x[0]) + sym.sinh(x[1]) * sym.cosh(x[2]),
        "inverse": sym.atan(x[0] * x[1]) + sym.asin(0.5 * x[2]) + sym.acos(0.4 * u[0])
        + sym.atan2(x[1], 2.0 + x[0]),
        "kinks": abs(x[0] - 0.3) * x[1] + sym.max(x[0], x[2]) - sym.min(x[1], u[1] * x[2]),
    }


ZOO_BOX = (np.array([-1.0, -1.0, -1.0]), np.array([1.0, 1.0, 1.0]))
ZOO_INPUTS = (np.array([-1.0, -1.0]), np.array([1.0, 1.0]))


@pytest.fixture
def zoo_variables():
    return sym.MakeVectorVariable(3, "x"), sym.MakeVectorVariable(2, "u")


def chain_urdf(links: int, actuated=None, floating: bool = False, masses=None,
               effort: float | None = None) -> str:
    """A planar chain of ``links`` pendulum links (1 kg at 0.5 m below each joint, 1 m apart)."""
    actuated = range(links) if actuated is None else actuated
    masses = masses if masses is not None else [1.0] * links
    parts = ['<?xml version="1.0"?>', '<robot name="chain">', '<link name="base"/>']
    if not floating:
        parts.append('<joint name="weld" type="fixed"><parent link="world"/>'
                     '<child link="base"/></joint>')
    parent = "base"
    for k in range(links):
        inertial = ("" if masses[k] == 0 else
                    f'<inertial><origin xyz="0 0 -0.5"/><mass value="{masses[k]}"/>'
                    '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>'
                    '</inertial>')
        parts.append(f'<link name="l{k}">{inertial}</link>')
        origin = '<origin xyz="0 0 -1"/>' if k else ""
        limit = f'<limit effort="{effort}"/>' if effort is not None else ""
        parts.append(f'<joint name="j{k}" type="continuous"><parent link="{parent}"/>'
                     f'<child link="l{k}"/>{origin}<axis xyz="0 1 0"/>{limit}'
                     '<dynamics damping="0.05"/></joint>')
        if k in actuated:
            parts.append(f'<transmission type="SimpleTransmission" name="t{k}">'
                         f'<actuator name="a{k}"/><joint name="j{k}"/>'
                         '<mechanicalReduction>1</mechanicalReduction></transmission>')
        parent = f"l{k}"
    parts.append("</robot>")
    return "\n".join(parts)


def multibody_from_text(text: str, kind: str = "urdf") -> MultibodyPlant:
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModelsFromString(text, kind)
    plant.Finalize()
    return plant
