"""The expression graph: one walk per tree, shared subexpressions, derivatives equal to Drake's."""

import numpy as np
import pydrake.symbolic as sym
import pytest
from pydrake.autodiffutils import AutoDiffXd

from systems.errors import UnsupportedExpressionError
from systems.plants.compiled import (
    NUMPY_NAMESPACE,
    CompiledVectorField,
    compile_source,
    generate_source,
)
from systems.plants.expression_graph import ExpressionGraph
from tests.plants.conftest import ZOO_BOX, ZOO_INPUTS, zoo

AGREEMENT = 1e-12  # two evaluations of the same formula in floating point (relative)
POINTS = 200


def _points(rng, count=POINTS):
    return rng.uniform(ZOO_BOX[0], ZOO_BOX[1], (count, 3)), rng.uniform(*ZOO_INPUTS, (count, 2))


def _evaluate_nodes(graph, nodes, X, U):
    """The nodes at many points through the compiled numpy function."""
    arguments = [f"x[{i}]" for i in range(3)] + [f"u[{j}]" for j in range(2)]
    function = compile_source(generate_source(graph, nodes, arguments, "g"), "g",
                              NUMPY_NAMESPACE)
    values = function(X.T, U.T)
    return np.array([np.broadcast_to(v, X.shape[:1]) for v in values]).T


def _drake(expression, x, u, X, U):
    out = np.empty(X.shape[0])
    for k in range(X.shape[0]):
        env = {**dict(zip(x, X[k], strict=True)), **dict(zip(u, U[k], strict=True))}
        out[k] = expression.Evaluate(env)
    return out


def test_common_subexpressions_become_one_node(zoo_variables):
    x, u = zoo_variables
    graph = ExpressionGraph(list(x) + list(u))
    first = graph.add_expression(sym.sin(x[0]) * x[1] + sym.sin(x[0]))
    second = graph.add_expression(3.0 * sym.sin(x[0]))
    sines = [n for n in graph.reachable([first, second]) if graph.ops[n] == "sin"]
    assert len(sines) == 1
    assert graph.add_expression(sym.sin(x[0]) * x[1] + sym.sin(x[0])) == first


@pytest.mark.parametrize("label", sorted(zoo(*[sym.MakeVectorVariable(k, "v") for k in (3, 2)])))
def test_graph_and_its_rebuilt_expression_evaluate_like_drake(label, zoo_variables):
    x, u = zoo_variables
    expression = zoo(x, u)[label]
    graph = ExpressionGraph(list(x) + list(u))
    node = graph.add_expression(expression)
    X, U = _points(np.random.default_rng(0))
    expected = _drake(expression, x, u, X, U)
    np.testing.assert_allclose(_evaluate_nodes(graph, [node], X, U)[:, 0], expected,
                               rtol=AGREEMENT, atol=AGREEMENT)
    rebuilt = graph.to_expression(node)
    np.testing.assert_allclose(_drake(rebuilt, x, u, X, U), expected, rtol=AGREEMENT,
                               atol=AGREEMENT)


@pytest.mark.parametrize("label", sorted(zoo(*[sym.MakeVectorVariable(k, "v") for k in (3, 2)])))
def test_derivatives_equal_drake_and_autodiff(label, zoo_variables):
    """d/dx_j by the graph vs AutoDiffXd (all) and Drake's Differentiate (smooth ones)."""
    x, u = zoo_variables
    expression = zoo(x, u)[label]
    graph = ExpressionGraph(list(x) + list(u))
    node = graph.add_expression(expression)
    derivatives = [graph.derivative(node, j) for j in range(5)]
    X, U = _points(np.random.default_rng(1), 60)
    ours = _evaluate_nodes(graph, derivatives, X, U)
    # AutoDiffXd through the compiled generic function: Drake's arithmetic differentiates.
    field = CompiledVectorField.from_expressions(x, u, [expression, 0 * x[1], 0 * x[2]])
    for k in range(X.shape[0]):
        point = np.concatenate([X[k], U[k]])
        values = [AutoDiffXd(v, np.eye(5)[i]) for i, v in enumerate(point)]
        autodiff = field(np.array(values[:3]), np.array(values[3:]))[0].derivatives()
        np.testing.assert_allclose(ours[k], autodiff, rtol=1e-10, atol=1e-10)
        if label != "kinks":  # Drake's d|a| is an if_then_else with NaN at 0
            env = dict(zip(list(x) + list(u), point, strict=True))
            drake = [expression.Differentiate(v).Evaluate(env) for v in list(x) + list(u)]
            np.testing.assert_allclose(ours[k], drake, rtol=1e-10, atol=1e-10)


def test_structural_zeros_are_exact(zoo_variables):
    x, u = zoo_variables
    graph = ExpressionGraph(list(x) + list(u))
    node = graph.add_expression(sym.sin(x[0]) * u[0] + x[1])
    assert graph.derivative(node, 2) == graph.zero
    assert graph.derivative(node, 1) == graph.one
    assert graph.ops[graph.derivative(node, 0)] == "mul"


def test_foreign_variable_and_nan_are_refused_by_name(zoo_variables):
    x, u = zoo_variables
    graph = ExpressionGraph(list(x) + list(u))
    mass = sym.Variable("mass")
    with pytest.raises(UnsupportedExpressionError, match="'mass'") as info:
        graph.add_expression(mass * x[0])
    assert info.value.subexpression == "mass"
    with pytest.raises(UnsupportedExpressionError, match="NaN"):
        graph.add_expression(sym.Expression(np.nan) + x[0])


def test_piecewise_functions_of_the_variable_are_not_differentiable(zoo_variables):
    x, u = zoo_variables
    graph = ExpressionGraph(list(x) + list(u))
    for expression in (sym.ceil(x[0]) * x[1], sym.if_then_else(x[0] > 0, x[0], -x[0])):
        node = graph.add_expression(expression)
        with pytest.raises(UnsupportedExpressionError, match="not differentiable in x"):
            graph.derivative(node, 0)
    # a piecewise function of the input alone has a plain derivative in x
    node = graph.add_expression(sym.if_then_else(u[0] > 0, 1.0, 2.0) * x[0])
    assert graph.ops[graph.derivative(node, 0)] == "ite"


def test_deep_trees_do_not_hit_the_recursion_limit(zoo_variables):
    x, _ = zoo_variables
    expression = x[0]
    for k in range(3000):
        expression = sym.sin(expression) + 1e-3 * k
    graph = ExpressionGraph(list(x))
    node = graph.add_expression(expression)
    assert len(graph.reachable([node])) > 3000
    assert "sin" in graph.describe(node, ["a", "b", "c"], limit=80)
