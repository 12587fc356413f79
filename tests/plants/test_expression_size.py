"""The size guard of the symbolic route: measured before any stage, refused or re-routed."""

import numpy as np
import pydrake.symbolic as sym
import pytest

from systems.errors import ExpressionSizeError
from systems.plants import Plant
from systems.plants import expression_size as guard
from systems.plants.expression_size import expression_size

ACROBOT = "package://drake/examples/acrobot/Acrobot.urdf"


def test_the_size_counts_tree_nodes_with_repetition_and_stops_at_the_limit():
    x = sym.Variable("x")
    shared = sym.sin(x) * sym.cos(x)
    small = expression_size([shared])
    doubled = expression_size([shared * (shared + 1.0)])  # the same subtree counted twice
    assert small >= 5 and doubled >= 2 * small
    big = sum(sym.sin(k * x) for k in range(1, 400))
    assert expression_size([big], limit=500) == 501  # stops once past the limit
    assert expression_size([big], limit=10**6) > 1200


def test_from_symbolic_refuses_a_too_large_vector_field_naming_the_numeric_route():
    x, u = sym.MakeVectorVariable(2, "x"), sym.MakeVectorVariable(1, "u")
    huge = x[0] + u[0]
    for _ in range(16):  # shared inside Drake, but its tree doubles each time (2^16 leaves)
        huge = sym.sin(huge) * huge + x[1]
    with pytest.raises(ExpressionSizeError, match="route='numeric'") as refused:
        Plant.from_symbolic(x, u, [x[1], huge])
    assert refused.value.nodes > refused.value.limit == guard.MAX_EXPRESSION_NODES


def test_auto_takes_the_numeric_route_when_the_symbolic_f_is_too_large(monkeypatch):
    monkeypatch.setattr(guard, "MAX_EXPRESSION_NODES", 100)  # the acrobot's f has ~260
    assert Plant.from_multibody(ACROBOT).route == "numeric"
    with pytest.raises(ExpressionSizeError, match="more than 100 expression nodes"):
        Plant.from_multibody(ACROBOT, route="symbolic")
    monkeypatch.undo()
    plant = Plant.from_multibody(ACROBOT)
    assert plant.route == "symbolic"
    assert np.isfinite(plant.f(np.zeros(4), np.zeros(1))).all()
