"""The compiled vector field: numpy batches, floats, AutoDiffXd, Expressions agree with Drake."""

import pickle

import numpy as np
import pydrake.symbolic as sym
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, InitializeAutoDiff

from systems.plants.compiled import NUMPY_NAMESPACE, CompiledVectorField, compile_source
from tests.plants.conftest import ZOO_BOX, ZOO_INPUTS, zoo

AGREEMENT = 1e-12  # the same formula evaluated by Drake and by numpy (relative)


def _field(x, u):
    expressions = zoo(x, u)
    labels = sorted(expressions)
    return labels, [expressions[k] for k in labels]


def _drake_values(expressions, x, u, point, inputs):
    env = {**dict(zip(x, point, strict=True)), **dict(zip(u, inputs, strict=True))}
    return np.array([e.Evaluate(env) for e in expressions])


def test_batch_and_scalar_evaluation_equal_drake(zoo_variables):
    x, u = zoo_variables
    _, expressions = _field(x, u)
    compiled = CompiledVectorField.from_expressions(x, u, expressions)
    rng = np.random.default_rng(0)
    X = rng.uniform(*ZOO_BOX, (300, 3))
    U = rng.uniform(*ZOO_INPUTS, (300, 2))
    batch = np.array(compiled.batch(X.T, U.T)).T
    for k in range(X.shape[0]):
        expected = _drake_values(expressions, x, u, X[k], U[k])
        np.testing.assert_allclose(batch[k], expected, rtol=AGREEMENT, atol=AGREEMENT)
        np.testing.assert_allclose(np.array(compiled(X[k], U[k]), dtype=float), expected,
                                   rtol=AGREEMENT, atol=AGREEMENT)


def test_generic_function_takes_autodiff_and_expressions(zoo_variables):
    x, u = zoo_variables
    labels, expressions = _field(x, u)
    compiled = CompiledVectorField.from_expressions(x, u, expressions)
    point, inputs = np.array([0.3, -0.4, 0.5]), np.array([0.2, -0.7])
    values = InitializeAutoDiff(np.concatenate([point, inputs])).reshape(-1)
    result = compiled(values[:3], values[3:])
    assert all(isinstance(r, AutoDiffXd) for r in result)
    gradient = ExtractGradient(np.array(result))
    env = {**dict(zip(x, point, strict=True)), **dict(zip(u, inputs, strict=True))}
    smooth = [k for k, label in enumerate(labels) if label != "kinks"]  # Drake: NaN branches
    drake = np.array([[expressions[k].Differentiate(v).Evaluate(env) for v in list(x) + list(u)]
                      for k in smooth])
    np.testing.assert_allclose(gradient[smooth], drake, rtol=1e-10, atol=1e-10)
    # |x0 - 0.3| x1 + max(x0, x2) - min(x1, u1 x2) at x = (0.6, -0.4, 0.5), u = (0.2, -0.7):
    # d/dx0 = x1 + 1, d/dx1 = |x0 - 0.3| - 1 (the min is x1), the rest 0.
    values = InitializeAutoDiff(np.array([0.6, -0.4, 0.5, 0.2, -0.7])).reshape(-1)
    kinks = compiled(values[:3], values[3:])[labels.index("kinks")].derivatives()
    np.testing.assert_allclose(kinks, [0.6, -0.7, 0.0, 0.0, 0.0], atol=1e-12)
    symbolic = compiled(np.array([sym.Expression(v) for v in x]),
                        np.array([sym.Expression(v) for v in u]))
    np.testing.assert_allclose(_drake_values(symbolic, x, u, point, inputs),
                               _drake_values(expressions, x, u, point, inputs), rtol=AGREEMENT)


def test_if_then_else_evaluates_on_every_scalar_type(zoo_variables):
    x, u = zoo_variables
    expression = sym.if_then_else(sym.logical_and(x[0] > u[0], sym.logical_not(x[1] >= 0.5)),
                                  x[1], 2.0 * x[2])
    compiled = CompiledVectorField.from_expressions(x[:1], u[:1], [expression.Substitute(
        {x[1]: sym.Expression(0.25), x[2]: sym.Expression(3.0)})])
    np.testing.assert_array_equal(compiled.batch(np.array([[0.5, -0.5]]),
                                                 np.array([[0.0, 0.0]]))[0], [0.25, 6.0])
    assert float(compiled(np.array([0.5]), np.array([0.0]))[0]) == 0.25
    symbolic = compiled(np.array([sym.Expression(x[0])]), np.array([sym.Expression(u[0])]))[0]
    assert symbolic.Evaluate({x[0]: -1.0, u[0]: 0.0}) == 6.0


def test_source_computes_each_common_subexpression_once_and_runs_standalone(zoo_variables):
    x, u = zoo_variables
    expressions = [sym.sin(x[0]) * u[0], sym.sin(x[0]) + x[1], sym.cos(x[2])]
    compiled = CompiledVectorField.from_expressions(x, u, expressions)
    assert compiled.source.count("np.sin(x[0])") == 1
    assert compiled.source.startswith("def vector_field(x, u):")
    standalone = compile_source(compiled.source, "vector_field", NUMPY_NAMESPACE)
    X = np.random.default_rng(3).normal(size=(3, 50))
    U = np.random.default_rng(4).normal(size=(2, 50))
    np.testing.assert_array_equal(np.array(standalone(X, U)), np.array(compiled.batch(X, U)))


def test_pickles_as_its_source_text(zoo_variables):
    x, u = zoo_variables
    _, expressions = _field(x, u)
    compiled = CompiledVectorField.from_expressions(x, u, expressions)
    copy = pickle.loads(pickle.dumps(compiled))
    assert copy.source == compiled.source and (copy.n, copy.m) == (3, 2)
    X = np.random.default_rng(5).uniform(-1, 1, (3, 20))
    U = np.random.default_rng(6).uniform(-1, 1, (2, 20))
    np.testing.assert_array_equal(np.array(copy.batch(X, U)), np.array(compiled.batch(X, U)))


def test_autonomous_field_keeps_the_signature():
    x = sym.MakeVectorVariable(2, "x")
    compiled = CompiledVectorField.from_expressions(x, [], [x[1], -x[0]])
    assert compiled.source.startswith("def vector_field(x, u):")
    np.testing.assert_array_equal(compiled(np.array([1.0, 2.0]), np.zeros(0)), [2.0, -1.0])
