"""What every plant derives from its one vector field, cross-checked between the derived forms."""

import pickle

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd
from pydrake.symbolic import Expression
from pydrake.systems.primitives import Linearize

import systems.plants.plant as plant_module
from systems.box import Box
from systems.errors import DimensionError, ParameterError, ParameterTypeError
from systems.plants import Nonlinear3D, Pendulum, Plant, Unicycle
from systems.plants.scots_vehicle import ScotsVehicle

AGREEMENT = 1e-10  # Drake's evaluation vs numpy of the same expression
JACOBIAN_FD = 1e-6  # autodiff vs central differences

PLANTS = {
    "pendulum": (Pendulum, Box([-2, -3], [4, 1])),
    "nonlinear3d": (Nonlinear3D, Box([-4, -4, -4], [1, 1, 1])),
    "unicycle": (Unicycle, Box([-1, -1, 0.5], [1, 11, 2.5])),
}


@pytest.fixture(params=sorted(PLANTS))
def plant_and_box(request):
    make, box = PLANTS[request.param]
    return make(), box


def _random_points(plant, box, rng, count):
    X = box.sample(rng, count)
    U = plant.input_box.sample(rng, count)
    return X, U


def test_drake_system_derivatives_equal_numpy_evaluator(plant_and_box):
    plant, box = plant_and_box
    rng = np.random.default_rng(1)
    X, U = _random_points(plant, box, rng, 25)
    batch = plant.f_batch(X, U)
    system = plant.drake_system()
    context = system.CreateDefaultContext()
    for x, u, xdot in zip(X, U, batch, strict=True):
        context.SetContinuousState(x)
        system.get_input_port(0).FixValue(context, u)
        derivatives = system.EvalTimeDerivatives(context).CopyToVector()
        np.testing.assert_allclose(derivatives, xdot, atol=AGREEMENT)
        np.testing.assert_allclose(plant.f(x, u), xdot, atol=AGREEMENT)


def test_disturbed_system_adds_w_on_its_own_port(plant_and_box):
    plant, box = plant_and_box
    rng = np.random.default_rng(2)
    X, U = _random_points(plant, box, rng, 10)
    W = rng.uniform(-0.1, 0.1, size=X.shape)
    system = plant.disturbed_drake_system()
    context = system.CreateDefaultContext()
    for x, u, w, xdot in zip(X, U, W, plant.f_batch(X, U, W), strict=True):
        context.SetContinuousState(x)
        system.GetInputPort("u").FixValue(context, u)
        system.GetInputPort("w").FixValue(context, w)
        np.testing.assert_allclose(
            system.EvalTimeDerivatives(context).CopyToVector(), xdot, atol=AGREEMENT
        )
    np.testing.assert_allclose(
        system.GetOutputPort("x").Eval(context), X[-1], atol=0.0
    )


def test_systems_convert_to_autodiff_and_symbolic(plant_and_box):
    plant, _ = plant_and_box
    for system in (plant.drake_system(), plant.disturbed_drake_system()):
        assert system.ToAutoDiffXd() is not None
        assert system.ToSymbolic() is not None
    x = [AutoDiffXd(0.1, np.ones(1))] * plant.n
    u = [AutoDiffXd(0.2, np.ones(1))] * plant.m
    assert all(isinstance(v, AutoDiffXd | float) for v in plant.vector_field(x, u))
    _, _, expressions = plant.symbolic_dynamics
    assert all(isinstance(e, Expression) for e in expressions)


def test_jacobians_match_finite_differences_and_drake_linearize(plant_and_box):
    plant, box = plant_and_box
    rng = np.random.default_rng(3)
    X, U = _random_points(plant, box, rng, 5)
    h = 1e-6
    for x, u in zip(X, U, strict=True):
        A, B = plant.jacobians(x, u)
        A_fd = np.column_stack([(plant.f(x + h * e, u) - plant.f(x - h * e, u)) / (2 * h)
                                for e in np.eye(plant.n)])
        B_fd = np.column_stack([(plant.f(x, u + h * e) - plant.f(x, u - h * e)) / (2 * h)
                                for e in np.eye(plant.m)])
        np.testing.assert_allclose(A, A_fd, atol=JACOBIAN_FD)
        np.testing.assert_allclose(B, B_fd, atol=JACOBIAN_FD)
        # Drake's Linearize works at any point when asked not to check equilibrium.
        system = plant.drake_system()
        context = system.CreateDefaultContext()
        context.SetContinuousState(x)
        system.get_input_port(0).FixValue(context, u)
        linear = Linearize(system, context, equilibrium_check_tolerance=np.inf)
        np.testing.assert_allclose(linear.A(), A, atol=AGREEMENT)
        np.testing.assert_allclose(linear.B(), B, atol=AGREEMENT)


def test_growth_bound_dominates_sampled_jacobians(plant_and_box):
    """Eq. (4.1.16): L_ii >= D_i f_i and L_ij >= |D_j f_i| at dense random samples of the box."""
    plant, box = plant_and_box
    rng = np.random.default_rng(4)
    inputs = plant.input_box.sample(rng, 8)
    for u in inputs:
        L = plant.growth_bound_matrix(u, box)
        for x in box.sample(rng, 300):
            A, _ = plant.jacobians(x, u)
            off = ~np.eye(plant.n, dtype=bool)
            assert np.all(np.diag(L) >= np.diag(A) - 1e-12)
            assert np.all(L[off] >= np.abs(A[off]) - 1e-12)


def test_growth_bound_is_attained_at_a_sampled_point():
    """The pendulum's bound over a box containing x1 = 0 is tight: not merely large."""
    p = Pendulum()
    L = p.growth_bound_matrix([1.0], Box([-0.5, -1], [0.5, 1]))
    A, _ = p.jacobians([0.0, 0.0], [1.0])
    assert abs(A[1, 0]) == pytest.approx(L[1, 0])


def test_wrong_dimensions_raise_dimension_error():
    p = Pendulum()
    with pytest.raises(DimensionError, match=r"x must have shape \(2,\)"):
        p.f([0.0, 0.0, 0.0], [0.0])
    with pytest.raises(DimensionError, match=r"u must have shape \(1,\)"):
        p.f([0.0, 0.0], [0.0, 1.0])
    with pytest.raises(DimensionError, match=r"X must have shape \(N, 2\)"):
        p.f_batch(np.zeros((4, 3)), [0.0])
    with pytest.raises(DimensionError, match="rows"):
        p.f_batch(np.zeros((4, 2)), np.zeros((3, 1)))
    with pytest.raises(DimensionError, match="state_box"):
        p.growth_bound_matrix([0.0], Box([0.0], [1.0]))
    assert isinstance(DimensionError("x"), ValueError)


def test_plant_constructor_validates_its_arguments():
    def f(x, u):
        return [x[1], u[0]]

    with pytest.raises(DimensionError, match="input_box"):
        Plant("bad", f, ("q", "v"), ("a",), input_box=Box([-1, -1], [1, 1]))
    with pytest.raises(DimensionError, match="f returned 1 components"):
        Plant("bad", lambda x, u: [u[0]], ("q", "v"), ("a",), input_box=Box([-1], [1]))
    plant = Plant("no_bound", f, ("q", "v"), ("a",), input_box=Box([-1], [1]))
    # Without a hand-written L(u) the derived one is used: D_2 f_1 = 1, the rest 0.
    np.testing.assert_allclose(plant.growth_bound_matrix([0.0], Box([0, 0], [1, 1])),
                               [[0, 1], [0, 0]], rtol=1e-12)
    with pytest.raises(ParameterError, match="needs a state_box"):
        plant.growth_bound_matrix([0.0])


def test_batch_evaluator_broadcasts_constant_components():
    plant = Plant("constant", lambda x, u: [1.0, 0 * x[0] + u[0]], ("a", "b"), ("u",),
                  input_box=Box([-1], [1]))
    xdot = plant.f_batch(np.zeros((3, 2)), np.array([[0.5], [0.25], [0.0]]))
    np.testing.assert_allclose(xdot, [[1, 0.5], [1, 0.25], [1, 0]])


def _module_level_field(x, u):
    return [x[1], u[0]]


def test_plants_pickle_by_reconstruction(plant_and_box):
    assert pickle.loads(pickle.dumps(ScotsVehicle())).name == "scots_vehicle"
    plant, box = plant_and_box
    copy = pickle.loads(pickle.dumps(plant))
    assert type(copy) is type(plant)
    X, U = _random_points(plant, box, np.random.default_rng(5), 4)
    np.testing.assert_array_equal(copy.f_batch(X, U), plant.f_batch(X, U))
    generic = Plant("di", _module_level_field, ("q", "v"), ("a",), input_box=Box([-1], [1]))
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(generic)).f([1, 2], [3]), [2, 3])


def test_batch_input_of_the_wrong_shape_names_u():
    p = Unicycle()
    X = np.zeros((5, 3))
    with pytest.raises(DimensionError, match=r"U must have shape \(5, 2\).*or \(2,\).*\(3,\)"):
        p.f_batch(X, [1.0, 2.0, 3.0])
    with pytest.raises(DimensionError, match=r"U must have shape"):
        p.f_batch(X, np.zeros((5, 3)))
    with pytest.raises(DimensionError, match=r"W must have shape"):
        p.f_batch(X, [1.0, 0.0], W=np.zeros((4, 3)))
    one_input = Pendulum()
    np.testing.assert_array_equal(one_input.f_batch(np.zeros((4, 2)), np.ones(4)),
                                  one_input.f_batch(np.zeros((4, 2)), np.ones((4, 1))))


def test_nan_points_and_tolerances_are_refused():
    p = Pendulum()
    with pytest.raises(ParameterError, match="tolerance.*NaN|tolerance must be"):
        p.check_equilibrium([np.pi, 0.0], [0.0], tolerance=float("nan"))
    with pytest.raises(ParameterError, match="tolerance"):
        p.linearize([np.pi, 0.0], [0.0], tolerance=-1.0)
    with pytest.raises(ParameterError, match=r"x must not contain NaN"):
        p.jacobians([np.nan, 0.0], [0.0])
    with pytest.raises(ParameterError, match=r"u must not contain NaN"):
        p.linearize([np.pi, 0.0], [np.nan])
    with pytest.raises(ParameterTypeError, match="x must be an array of real numbers"):
        p.f("pi", [0.0])
    p.check_equilibrium([np.pi, 0.0], [0.0], tolerance=np.inf)  # accepts anything, by request


def test_constructor_arguments_are_validated_by_name():
    def f(x, u):
        return [x[1], u[0]]

    box = Box([-1], [1])
    with pytest.raises(ParameterError, match="state_names must be a sequence of strings"):
        Plant("bad", f, "qv", ("a",), box)
    with pytest.raises(ParameterError, match=r"state_names repeats \['q'\]"):
        Plant("bad", f, ("q", "q"), ("a",), box)
    with pytest.raises(ParameterError, match="input_names must hold non-empty strings"):
        Plant("bad", f, ("q", "v"), (1,), box)
    with pytest.raises(ParameterError, match="vector_field must be a callable"):
        Plant("bad", [0, 1], ("q", "v"), ("a",), box)
    with pytest.raises(ParameterError, match="growth_bound must be a callable"):
        Plant("bad", f, ("q", "v"), ("a",), box, growth_bound=np.eye(2))
    with pytest.raises(ParameterTypeError, match="input_box must be a Box"):
        Plant("bad", f, ("q", "v"), ("a",), [-1, 1])
    with pytest.raises(ParameterTypeError, match="state_box must be a Box"):
        Plant("bad", f, ("q", "v"), ("a",), box, state_box=[[0, 0], [1, 1]])
    with pytest.raises(ParameterTypeError, match="Plant name must be a str"):
        Plant(None, f, ("q", "v"), ("a",), box)


def test_module_docstring_cites_only_the_repository():
    assert "DESIGN.md" not in plant_module.__doc__
