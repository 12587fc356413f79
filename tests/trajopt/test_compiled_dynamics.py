"""The numba kernels of compiled_dynamics against the numpy forms they replace."""

import numpy as np
import pytest

from systems.box import Box
from systems.plants import Nonlinear3D, Pendulum
from systems.plants.cart_pole import cartpole
from systems.plants.pendulum import PendulumParameters
from systems.plants.plant import Plant
from systems.trajopt import TrajectoryProblem, compiled_dynamics
from systems.trajopt.compiled_dynamics import module_source
from systems.trajopt.dynamics import DynamicsDerivatives
from systems.trajopt.rk4_sensitivity import rk4_sensitivity

AGREEMENT = 1e-13
"""Same arithmetic in another order of evaluation: a few ulps of values of order 1-100."""
STEP = 1e-6
DIFFERENCES = 1e-6

PLANTS = [Pendulum(), Nonlinear3D(), cartpole()]


def _problem(plant, num_segments=6):
    return TrajectoryProblem(plant=plant, num_segments=num_segments,
                             initial_state=np.zeros(plant.n), goal_state=np.zeros(plant.n),
                             final_time=1.0)


@pytest.mark.parametrize("plant", PLANTS, ids=lambda p: p.name)
def test_compiled_evaluation_is_the_numpy_one(plant):
    rng = np.random.default_rng(1)
    X, U = rng.normal(size=(plant.n, 17)), rng.normal(size=(plant.m, 17))
    compiled = DynamicsDerivatives(plant, "compiled")
    generated = DynamicsDerivatives(plant, "generated")
    assert compiled.source == "compiled" and compiled.compiled is not None
    assert generated.compiled is None
    for a, b in zip(compiled(X, U), generated(X, U), strict=True):
        np.testing.assert_allclose(a, b, rtol=AGREEMENT, atol=AGREEMENT)


@pytest.mark.parametrize("free", [False, True])
@pytest.mark.parametrize("plant", PLANTS, ids=lambda p: p.name)
def test_compiled_rk4_is_the_numpy_recursion(plant, free):
    problem = _problem(plant)
    rng = np.random.default_rng(2)
    X, U = rng.normal(size=(6, plant.n)), rng.normal(size=(6, plant.m))
    h = rng.uniform(0.05, 0.2, size=6)
    fast = rk4_sensitivity(DynamicsDerivatives(plant, "compiled"), problem, X, U, h, 4, free)
    slow = rk4_sensitivity(DynamicsDerivatives(plant, "generated"), problem, X, U, h, 4, free)
    assert fast.states.shape == slow.states.shape
    assert fast.sensitivities.shape == slow.sensitivities.shape
    np.testing.assert_allclose(fast.states, slow.states, rtol=AGREEMENT, atol=AGREEMENT)
    np.testing.assert_allclose(fast.sensitivities, slow.sensitivities, rtol=AGREEMENT,
                               atol=AGREEMENT)


@pytest.mark.parametrize("plant", [Pendulum(), cartpole()], ids=lambda p: p.name)
def test_compiled_sensitivities_match_central_differences(plant):
    problem = _problem(plant, num_segments=5)
    dynamics = DynamicsDerivatives(plant, "compiled")
    rng = np.random.default_rng(3)
    X, U, t_f = rng.normal(size=(3, plant.n)), rng.normal(size=(3, plant.m)), 1.0

    def final_states(X, U, t_f):
        return rk4_sensitivity(dynamics, problem, X, U, t_f / 5, 3, True).states[-1]

    exact = rk4_sensitivity(dynamics, problem, X, U, t_f / 5, 3, True).sensitivities[-1]
    for column in range(plant.n + plant.m + 1):
        shifts = [np.zeros_like(X), np.zeros_like(U), 0.0]
        if column < plant.n:
            shifts[0][:, column] = STEP
        elif column < plant.n + plant.m:
            shifts[1][:, column - plant.n] = STEP
        else:
            shifts[2] = STEP
        plus = final_states(X + shifts[0], U + shifts[1], t_f + shifts[2])
        minus = final_states(X - shifts[0], U - shifts[1], t_f - shifts[2])
        np.testing.assert_allclose(exact[:, :, column], (plus - minus) / (2 * STEP),
                                   atol=DIFFERENCES)


def test_a_failed_compile_falls_back_to_the_numpy_form(monkeypatch, caplog):
    def broken(*arguments):
        raise RuntimeError("no compiler here")

    monkeypatch.setattr("systems.trajopt.dynamics.CompiledDynamics", broken)
    plant = Pendulum()
    dynamics = DynamicsDerivatives(plant, "compiled")
    assert dynamics.source == "generated" and dynamics.compiled is None
    assert "numba could not compile" in caplog.text
    F, A, B = dynamics(np.array([[0.3], [0.1]]), np.array([[0.5]]))
    np.testing.assert_allclose(F[:, 0], plant.f(np.array([0.3, 0.1]), np.array([0.5])))


def test_a_plant_without_inputs_compiles():
    plant = Plant("oscillator", lambda x, u: [x[1], -x[0]], ("q", "v"), (),
                  Box(np.zeros(0), np.zeros(0)))
    dynamics = DynamicsDerivatives(plant, "compiled")
    assert dynamics.source == "compiled"
    F, A, B = dynamics(np.array([[1.0, 2.0], [0.0, 1.0]]), np.zeros((0, 2)))
    np.testing.assert_allclose(F, [[0.0, 1.0], [-1.0, -2.0]])
    np.testing.assert_allclose(A[1], [[0.0, 1.0], [-1.0, 0.0]])
    assert B.shape == (2, 2, 0)


def test_unknown_source_and_foreign_text_are_refused():
    with pytest.raises(ValueError, match="source must be one of"):
        DynamicsDerivatives(Pendulum(), "symbolic")
    with pytest.raises(ValueError, match="does not define evaluate"):
        module_source("def f(x):\n    return x\n", 1, 0, "p")


def test_the_module_is_named_by_its_text():
    plant = Pendulum()
    first = DynamicsDerivatives(plant, "compiled").compiled
    second = DynamicsDerivatives(Pendulum(), "compiled").compiled
    assert first.key == second.key and first.module is second.module
    assert compiled_dynamics.MODULE_FORMAT >= 1
    heavier = DynamicsDerivatives(Pendulum(PendulumParameters(mass=2.0)), "compiled").compiled
    assert heavier.key != first.key
