"""DynamicsDerivatives: generated and forward-jet sources agree; unsupported plants fall back."""

import numpy as np
import pytest

from systems.box import Box
from systems.plants import Nonlinear3D, Pendulum
from systems.plants.cart_pole import cartpole
from systems.plants.plant import Plant
from systems.trajopt.dynamics import DynamicsDerivatives, dynamics_derivatives

AGREEMENT = 1e-12


@pytest.mark.parametrize("plant", [Pendulum(), Nonlinear3D(), cartpole()], ids=lambda p: p.name)
def test_generated_and_jets_agree(plant):
    rng = np.random.default_rng(0)
    X, U = rng.normal(size=(plant.n, 11)), rng.normal(size=(plant.m, 11))
    generated = DynamicsDerivatives(plant, "generated")
    jets = DynamicsDerivatives(plant, "forward_jet")
    assert generated.source == "generated" and jets.source == "forward_jet"
    for a, b in zip(generated(X, U), jets(X, U), strict=True):
        np.testing.assert_allclose(a, b, atol=AGREEMENT)


def _saturated(x, u):
    return [x[1], np.tanh(u[0]) - abs(x[0])]  # abs has no derivative the generator writes


def test_a_plant_with_an_untranslatable_node_uses_jets():
    plant = Plant("abs_plant", _saturated, ("p", "v"), ("u",), Box([-1.0], [1.0]))
    dynamics = DynamicsDerivatives(plant)
    assert dynamics.source == "forward_jet"  # d|x|/dx is an if_then_else in Drake
    X, U = np.array([[0.3, -0.2], [1.0, 2.0]]), np.array([[0.5, -0.5]])
    F, A, B = dynamics(X, U)
    np.testing.assert_allclose(F[:, 0], plant.f(X[:, 0], U[:, 0]), atol=AGREEMENT)
    np.testing.assert_allclose(A[1], plant.jacobians(X[:, 1], U[:, 1])[0], atol=AGREEMENT)


def test_one_evaluator_per_plant_object():
    plant = Pendulum()
    assert dynamics_derivatives(plant) is dynamics_derivatives(plant)
