"""Generated numpy code for f and its Jacobian: against Drake's AutoDiff on the same plant."""

import numpy as np
import pytest
from pydrake.symbolic import MakeVectorVariable, if_then_else, sin

from systems.plants import Nonlinear3D, Pendulum, Unicycle
from systems.plants.cart_pole import cartpole
from systems.trajopt.codegen import UnsupportedExpressionError, compile_source, generate_source

EXACT = 1e-12
"""Generated code and AutoDiffXd evaluate the same formulas: agreement to rounding."""

PLANTS = [Pendulum(), Nonlinear3D(), Unicycle(), cartpole()]


@pytest.mark.parametrize("plant", PLANTS, ids=lambda p: p.name)
def test_generated_f_and_jacobian_match_autodiff(plant):
    source, mask = generate_source(*plant.symbolic_dynamics)
    evaluate = compile_source(source)
    rng = np.random.default_rng(3)
    X, U = rng.normal(size=(plant.n, 7)), rng.normal(size=(plant.m, 7))
    F, J = np.empty((plant.n, 7)), np.zeros((plant.n, plant.n + plant.m, 7))
    evaluate(X, U, F, J)
    for k in range(7):
        A, B = plant.jacobians(X[:, k], U[:, k])
        np.testing.assert_allclose(F[:, k], plant.f(X[:, k], U[:, k]), atol=EXACT)
        np.testing.assert_allclose(J[:, :, k], np.hstack([A, B]), atol=EXACT)
        assert np.all(np.hstack([A, B])[~mask] == 0.0)  # the mask covers every nonzero


def test_common_subexpressions_are_computed_once():
    x = MakeVectorVariable(2, "x")
    u = MakeVectorVariable(1, "u")
    s = sin(x[0])
    source, _ = generate_source(x, u, np.array([s * x[1], s + u[0]]))
    assert source.count("np.sin(") == 1


def test_unsupported_node_raises_its_own_error():
    x = MakeVectorVariable(2, "x")
    u = MakeVectorVariable(1, "u")
    with pytest.raises(UnsupportedExpressionError, match="IfThenElse"):
        generate_source(x, u, np.array([if_then_else(x[0] > 0, x[1], u[0]), x[0]]))
