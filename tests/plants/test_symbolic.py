"""Plant.from_symbolic: the same plant as the hand-written one, through every stage."""

import dataclasses
import pickle

import numpy as np
import pydrake.symbolic as sym
import pytest

from systems.box import Box
from systems.errors import DimensionError, ParameterTypeError, UnsupportedExpressionError
from systems.lqr import TwoStageTrackerOptions, design_two_stage_tracker
from systems.plants import Nonlinear3D, Pendulum, Plant, Unicycle
from systems.plants.compiled import CompiledVectorField
from systems.plants.symbolic import SymbolicModel, symbolic_model
from systems.trajopt import CollocationOptions, solve_trajectory
from systems.trajopt.catalog import pendulum_swing_up

EXACT = 1e-12
SOLVER = 1e-6  # two SNOPT runs on the same problem, one plant per way of writing it


def _pendulum(x, u):
    return [x[1], -19.6 * sym.sin(x[0]) - 0.4 * x[1] + 4.0 * u[0]]


def _nonlinear3d(x, u):
    return [-sym.cos(u[0]) + sym.sin(x[2]) + 1.0, sym.sin(u[0]) + sym.sin(x[0]),
            sym.exp(x[1]) + u[0] - 1.0]


def _unicycle(x, u):
    return [u[0] * sym.cos(x[2]), u[0] * sym.sin(x[2]), u[1]]


PAPER = {"pendulum": (Pendulum, _pendulum), "nonlinear3d": (Nonlinear3D, _nonlinear3d),
         "unicycle": (Unicycle, _unicycle)}


def _symbolic_twin(name):
    make, field = PAPER[name]
    hand = make()
    x, u = sym.MakeVectorVariable(hand.n, "x"), sym.MakeVectorVariable(hand.m, "u")
    return hand, Plant.from_symbolic(x, u, field(x, u), state_names=hand.state_names,
                                     input_names=hand.input_names, input_box=hand.input_box,
                                     name=name)


@pytest.mark.parametrize("name", sorted(PAPER))
def test_equals_the_hand_written_plant_at_random_points(name):
    hand, plant = _symbolic_twin(name)
    rng = np.random.default_rng(0)
    X = rng.uniform(-4, 4, (500, hand.n))
    U = rng.uniform(-2, 2, (500, hand.m))
    np.testing.assert_allclose(plant.f_batch(X, U), hand.f_batch(X, U), rtol=EXACT, atol=EXACT)
    for x, u in zip(X[:20], U[:20], strict=True):
        np.testing.assert_allclose(plant.f(x, u), hand.f(x, u), rtol=EXACT, atol=EXACT)
        for ours, theirs in zip(plant.jacobians(x, u), hand.jacobians(x, u), strict=True):
            np.testing.assert_allclose(ours, theirs, rtol=EXACT, atol=EXACT)
    assert plant.drake_system().ToAutoDiffXd() is not None


def test_collocation_and_the_two_stage_tracker_work_as_with_the_hand_plant():
    _, plant = _symbolic_twin("pendulum")
    problem = dataclasses.replace(pendulum_swing_up(), final_input=np.zeros(1))
    references = [solve_trajectory(dataclasses.replace(problem, plant=p), CollocationOptions())
                  for p in (problem.plant, plant)]
    assert references[1].t_f == pytest.approx(references[0].t_f, rel=SOLVER)
    options = TwoStageTrackerOptions(Q=np.diag([10.0, 1.0]), R=np.array([[20.0]]))
    trackers = [design_two_stage_tracker(p, r, options)
                for p, r in zip((problem.plant, plant), references, strict=True)]
    np.testing.assert_allclose(trackers[1].S_stage1, trackers[0].S_stage1, rtol=1e-9)


def test_pickles_as_source_text_with_the_same_identity():
    _, plant = _symbolic_twin("unicycle")
    copy = pickle.loads(pickle.dumps(plant))
    assert copy.identity() == plant.identity()
    X = np.random.default_rng(1).uniform(-1, 1, (50, 3))
    np.testing.assert_array_equal(copy.f_batch(X, [1.0, 0.5]), plant.f_batch(X, [1.0, 0.5]))
    assert "np.cos(x[2])" in plant.compiled_vector_field().source


def test_default_names_bounds_and_derived_growth_bound():
    x, u = sym.MakeVectorVariable(2, "q"), sym.MakeVectorVariable(1, "tau")
    plant = Plant.from_symbolic(x, u, [x[1], u[0] - sym.sin(x[0])])
    assert plant.state_names == ("q(0)", "q(1)") and plant.input_names == ("tau(0)",)
    assert not plant.input_box.is_bounded and not plant.has_growth_bound
    np.testing.assert_allclose(plant.growth_bound_matrix([0.0], Box([-1, -1], [1, 1])),
                               [[0, 1], [1, 0]], rtol=EXACT)
    same = [sym.Variable("a"), sym.Variable("a")]
    assert Plant.from_symbolic(same, [], [same[1], same[0]]).state_names == ("x0", "x1")


def test_bad_arguments_are_named():
    x, u = sym.MakeVectorVariable(2, "x"), sym.MakeVectorVariable(1, "u")
    with pytest.raises(ParameterTypeError, match=r"x\[1\] must be a pydrake.symbolic.Variable"):
        Plant.from_symbolic([x[0], 1.0], u, [x[1], u[0]])
    with pytest.raises(DimensionError, match="f has 1 components but x has 2"):
        Plant.from_symbolic(x, u, [x[1]])
    with pytest.raises(DimensionError, match="distinct"):
        Plant.from_symbolic(x, [x[0]], [x[1], x[0]])
    with pytest.raises(UnsupportedExpressionError, match="'mass'"):
        Plant.from_symbolic(x, u, [x[1], u[0] / sym.Variable("mass")])
    with pytest.raises(ParameterTypeError, match=r"f\[0\] must be an Expression"):
        Plant.from_symbolic(x, u, ["x1", u[0]])


def test_the_converter_returns_plain_data_and_the_plant_builds_itself():
    """symbolic_model hands Plant.from_model its arguments; the two routes give one plant."""
    x, u = sym.MakeVectorVariable(2, "x"), sym.MakeVectorVariable(1, "u")
    model = symbolic_model(x, u, _pendulum(x, u), state_names=("theta", "theta_dot"),
                           input_names=("torque",), name="pendulum")
    assert isinstance(model, SymbolicModel) and isinstance(model.vector_field,
                                                           CompiledVectorField)
    np.testing.assert_allclose(model.f([0.0, 1.0], [0.5]), [1.0, 1.6], rtol=EXACT)
    plant = Plant.from_model(model)
    assert plant.identity() == Plant.from_symbolic(
        x, u, _pendulum(x, u), state_names=("theta", "theta_dot"), input_names=("torque",),
        name="pendulum").identity()
    with pytest.raises(ParameterTypeError, match="from_model"):
        Plant.from_model({"name": "pendulum"})
