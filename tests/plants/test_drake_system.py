"""Plant.from_system: Drake's example systems as Plants, and clear refusals."""

import numpy as np
import pydrake.symbolic as sym
import pytest
from pydrake.examples import PendulumPlant, QuadrotorPlant, VanDerPolOscillator
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import LeafSystem
from pydrake.systems.primitives import LinearSystem, SymbolicVectorSystem

from systems.box import Box
from systems.errors import PlantConversionError
from systems.lqr.stage1 import design_stage1
from systems.plants import Pendulum, Plant

TABLE_2_1 = 1e-12  # PendulumPlant with the paper's parameters vs our pendulum


def _pendulum_plant_with_table_2_1():
    system = PendulumPlant()
    context = system.CreateDefaultContext()
    parameters = system.get_mutable_parameters(context)
    parameters.set_mass(1.0)
    parameters.set_length(0.5)
    parameters.set_damping(0.1)
    parameters.set_gravity(9.8)
    return system, context


def test_drakes_pendulum_with_table_2_1_parameters_is_our_pendulum():
    system, context = _pendulum_plant_with_table_2_1()
    plant = Plant.from_system(system, context, state_names=("theta", "theta_dot"))
    ours = Pendulum()
    rng = np.random.default_rng(0)
    X = rng.uniform(-2 * np.pi, 2 * np.pi, (1000, 2)) * [1, 2]
    U = rng.uniform(-5, 5, (1000, 1))
    np.testing.assert_allclose(plant.f_batch(X, U), ours.f_batch(X, U), rtol=TABLE_2_1,
                               atol=TABLE_2_1)
    np.testing.assert_allclose(plant.linearize([np.pi, 0], [0])[0],
                               ours.linearize([np.pi, 0], [0])[0], rtol=TABLE_2_1)
    assert plant.input_names == ("tau",) and plant.name == "PendulumPlant"
    default = Plant.from_system(PendulumPlant())  # g = 9.81 by default: another plant
    assert default.identity()["dynamics_sha256"] != plant.identity()["dynamics_sha256"]


def test_van_der_pol_is_an_autonomous_plant():
    plant = Plant.from_system(VanDerPolOscillator())
    assert (plant.n, plant.m) == (2, 0)
    x = np.array([0.7, -0.3])
    mu = 1.0  # VanDerPolOscillator's default
    np.testing.assert_allclose(plant.f(x, []), [x[1], -x[0] + mu * (1 - x[0] ** 2) * x[1]],
                               rtol=1e-14)
    A, B = plant.jacobians(x, [])
    assert B.shape == (2, 0)
    np.testing.assert_allclose(A, [[0, 1], [-1 - 2 * mu * x[0] * x[1], mu * (1 - x[0] ** 2)]],
                               rtol=1e-14)
    simulator = Simulator(plant.drake_system())
    simulator.get_mutable_context().SetContinuousState(x)
    simulator.AdvanceTo(1.0)  # it simulates without an input port
    np.testing.assert_allclose(plant.growth_bound_matrix([], Box([-1, -1], [1, 1])),
                               [[0, 1], [3, 1]], rtol=1e-12)


def test_quadrotor_converts_and_gets_a_stage_1_lqr_at_hover():
    plant = Plant.from_system(QuadrotorPlant())
    assert (plant.n, plant.m) == (12, 4)
    hover = np.full(4, 0.775 * 9.81 / 4)  # QuadrotorPlant: m = 0.775 kg, g = 9.81
    stage1 = design_stage1(plant, np.zeros(12), hover, np.eye(12), np.eye(4))
    assert stage1.K.shape == (4, 12)
    assert np.max(stage1.closed_loop_eigenvalues.real) < 0
    with pytest.raises(ValueError, match="not an equilibrium"):
        plant.check_equilibrium(np.zeros(12), np.zeros(4))


class _PythonSystem(LeafSystem):
    def __init__(self):
        super().__init__()
        self.DeclareContinuousState(1)
        self.DeclareVectorInputPort("u", 1)


def test_a_system_without_symbolic_support_is_named():
    system = _PythonSystem()
    system.set_name("my_python_plant")
    with pytest.raises(PlantConversionError, match=r"_PythonSystem 'my_python_plant' does not "
                                                   r"convert to symbolic") as info:
        Plant.from_system(system)
    assert "my_python_plant" in info.value.source


def test_unsupported_structures_are_refused():
    multibody = MultibodyPlant(0.0)
    Parser(multibody).AddModelsFromUrl("package://drake/examples/acrobot/Acrobot.urdf")
    multibody.Finalize()
    with pytest.raises(PlantConversionError, match="from_multibody"):
        Plant.from_system(multibody)
    discrete = LinearSystem(np.eye(1), np.eye(1), np.eye(1), np.zeros((1, 1)), time_period=0.1)
    with pytest.raises(PlantConversionError, match="discrete"):
        Plant.from_system(discrete)
    with pytest.raises(PlantConversionError, match=r"2 input ports \['u', 'w'\]"):
        Plant.from_system(Pendulum().disturbed_drake_system())
    t, x = sym.Variable("t"), sym.MakeVectorVariable(1, "x")
    timed = SymbolicVectorSystem(time=t, state=x, dynamics=[t * x[0]], output=x)
    with pytest.raises(PlantConversionError, match="depend on time"):
        Plant.from_system(timed)
    with pytest.raises(PlantConversionError, match="must be a Drake System"):
        Plant.from_system("PendulumPlant")
