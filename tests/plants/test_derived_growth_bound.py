"""The derived growth bound: sound for every constructor (many seeds), as tight as the hand ones.

Soundness (eq. 4.1.16): on random state boxes, at an input value and over an
input cell, no sampled Jacobian entry exceeds its bound -- L_ii >= D_i f_i and
L_ij >= |D_j f_i| -- at random points and at every corner of the (x, u) box,
with no tolerance. The sampled Jacobians come from Drake, not from the code
under test: Drake's own symbolic Jacobian evaluated at many points, and
AutoDiffXd at some of them.
"""

from functools import cache

import numpy as np
import pydrake.symbolic as sym
import pytest
from pydrake.examples import AcrobotPlant, PendulumPlant, QuadrotorPlant, VanDerPolOscillator

from systems.abcd import AbstractionOptions, PlantAbstractionOptions, UniformGrid, abstract_plant
from systems.box import Box
from systems.errors import GrowthBoundError
from systems.plants import Nonlinear3D, Pendulum, Plant, Unicycle
from systems.plants.compiled import NUMPY_NAMESPACE, compile_source, generate_source
from systems.plants.expression_graph import ExpressionGraph
from systems.plants.scots_vehicle import ScotsVehicle
from tests.plants.conftest import chain_urdf, multibody_from_text, zoo

SEEDS = 25
RANDOM_POINTS = 1500
AUTODIFF_POINTS = 15
HAND_AGREEMENT = 1e-12  # derived vs hand: both exact ranges, the derived one rounded outward
TIGHT_ENOUGH = 1.10  # the criterion: within 10% of the hand bound

CARTPOLE = "package://drake/examples/multibody/cart_pole/cart_pole.sdf"
ACROBOT = "package://drake/examples/acrobot/Acrobot.urdf"


def _zoo_plant(labels):
    x, u = sym.MakeVectorVariable(3, "x"), sym.MakeVectorVariable(2, "u")
    expressions = zoo(x, u)
    return Plant.from_symbolic(x, u, [expressions[k] for k in labels],
                               input_box=Box([-1.0, -1.0], [1.0, 1.0]), name="_".join(labels))


def _from_system(system):
    return Plant.from_system(system)


CASES = {
    # name: (make plant, state region, input region)
    "pendulum": (Pendulum, Box([-4, -4], [4, 4]), Box([-5], [5])),
    "nonlinear3d": (Nonlinear3D, Box([-3, -3, -3], [3, 3, 3]), Box([-5], [5])),
    "unicycle": (Unicycle, Box([-5, -5, -4], [5, 5, 4]), Box([-2.4, -2.4], [2.4, 2.4])),
    "scots_vehicle": (ScotsVehicle, Box([0, 0, -3.5], [10, 10, 3.5]), Box([-1, -1], [1, 1])),
    "zoo_smooth": (lambda: _zoo_plant(["polynomial", "trigonometric", "exponential"]),
                   Box([-1, -1, -1], [1, 1, 1]), Box([-1, -1], [1, 1])),
    "zoo_rational": (lambda: _zoo_plant(["powers", "division", "hyperbolic"]),
                     Box([-1, -1, -1], [1, 1, 1]), Box([-1, -1], [1, 1])),
    "zoo_kinks": (lambda: _zoo_plant(["inverse", "kinks", "polynomial"]),
                  Box([-1, -1, -1], [1, 1, 1]), Box([-1, -1], [1, 1])),
    "cart_pole_sdf": (lambda: Plant.from_multibody(CARTPOLE),
                      Box([-2, -4, -3, -6], [2, 4, 3, 6]), Box([-20], [20])),
    "acrobot_urdf": (lambda: Plant.from_multibody(ACROBOT), Box([-4, -4, -3, -3], [4, 4, 3, 3]),
                     Box([-10], [10])),
    "chain3_urdf": (lambda: Plant.from_multibody(multibody_from_text(chain_urdf(3))),
                    Box([-1, -1, -1, -1, -1, -1], [1, 1, 1, 1, 1, 1]), Box([-1] * 3, [1] * 3)),
    "acrobot_system": (lambda: _from_system(AcrobotPlant()),
                       Box([-4, -4, -3, -3], [4, 4, 3, 3]), Box([-10], [10])),
    "pendulum_system": (lambda: _from_system(PendulumPlant()), Box([-4, -4], [4, 4]),
                        Box([-5], [5])),
    "van_der_pol_system": (lambda: _from_system(VanDerPolOscillator()), Box([-3, -3], [3, 3]),
                           Box(np.zeros(0), np.zeros(0))),
    "quadrotor_system": (lambda: _from_system(QuadrotorPlant()),
                         Box([-2] * 3 + [-1.5] * 3 + [-2] * 6, [2] * 3 + [1.5] * 3 + [2] * 6),
                         Box([0] * 4, [5] * 4)),
}
FEW_SEEDS = {"chain3_urdf": 4, "acrobot_system": 8, "quadrotor_system": 8}


@cache
def _plant(name):
    return CASES[name][0]()


@cache
def _drake_jacobian(name):
    """Drake's symbolic D_x f, compiled for many points (None where Drake writes NaN branches)."""
    plant = _plant(name)
    x, u, f = plant.symbolic_dynamics
    jacobian = [e.Differentiate(v) for e in f for v in x]
    graph = ExpressionGraph(list(x) + list(u))
    try:
        nodes = [graph.add_expression(e) for e in jacobian]
    except ValueError:  # abs, min, max: d/dx is if_then_else(..., NaN, ...)
        return None
    arguments = [f"x[{i}]" for i in range(plant.n)] + [f"u[{j}]" for j in range(plant.m)]
    arguments += ["u[0]"] if plant.m == 0 else []
    return compile_source(generate_source(graph, nodes, arguments, "jacobian"), "jacobian",
                          NUMPY_NAMESPACE)


def _sampled_jacobians(name, X, U):
    plant = _plant(name)
    function = _drake_jacobian(name)
    if function is None:
        return np.array([plant.jacobians(x, u)[0] for x, u in zip(X, U, strict=True)])
    values = function(X.T, U.T)
    return np.stack([np.broadcast_to(v, X.shape[:1]) for v in values], axis=1).reshape(
        -1, plant.n, plant.n)


def _random_box(rng, region: Box) -> Box:
    scale = rng.choice([1e-3, 0.1, 0.5])
    width = region.width * rng.uniform(0, scale, region.dim)
    lower = rng.uniform(region.lower, region.upper - width)
    return Box(lower, lower + width)


def _points(rng, state_box: Box, input_box: Box, count: int):
    """Random (x, u) in the boxes, plus the corners of the (x, u) box (or 4096 of them)."""
    dim = state_box.dim + input_box.dim
    lower = np.concatenate([state_box.lower, input_box.lower])
    upper = np.concatenate([state_box.upper, input_box.upper])
    random = rng.uniform(lower, upper, (count, dim))
    if dim <= 12:
        bits = (np.arange(2**dim)[:, None] >> np.arange(dim)) & 1
    else:
        bits = rng.integers(0, 2, (4096, dim))
    corners = np.where(bits == 1, upper, lower)
    points = np.concatenate([random, corners])
    return points[:, :state_box.dim], points[:, state_box.dim:]


def _assert_dominates(L, J, context):
    diagonal = np.einsum("kii->ki", J)
    assert np.all(diagonal <= np.diag(L)), (context, np.max(diagonal - np.diag(L)))
    off = ~np.eye(L.shape[0], dtype=bool)
    excess = np.abs(J[:, off]) - L[off]
    assert np.all(excess <= 0.0), (context, excess.max())


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(CASES))
def test_no_sampled_jacobian_entry_exceeds_the_derived_bound(name):
    plant = _plant(name)
    _, region, inputs = CASES[name]
    for seed in range(FEW_SEEDS.get(name, SEEDS)):
        rng = np.random.default_rng(seed)
        box = _random_box(rng, region)
        cells = [Box(*(2 * [inputs.sample(rng, 1)[0]]))] if plant.m else [inputs]
        if plant.m:
            cells.append(_random_box(rng, inputs))
        for cell in cells:
            L = plant.derived_growth_bound_matrix(cell, box)
            X, U = _points(rng, box, cell, RANDOM_POINTS)
            _assert_dominates(L, _sampled_jacobians(name, X, U), (name, seed, box, cell))
            autodiff = np.array([plant.jacobians(x, u)[0] for x, u in
                                 zip(X[:AUTODIFF_POINTS], U[:AUTODIFF_POINTS], strict=True)])
            _assert_dominates(L, autodiff, (name, seed, "autodiff"))


@pytest.mark.parametrize("name", ["pendulum", "nonlinear3d", "unicycle", "scots_vehicle"])
def test_derived_bound_beside_the_hand_bound(name):
    """The issue's criterion: equal to, or within 10% of, today's hand-written L(u).

    The paper's three hand bounds are exact ranges over the box, and the derived
    ones equal them (to the outward rounding). SCOTS's vehicle bound
    |u_1| / cos(alpha) holds on every box; the derived one is never larger, and
    smaller on heading boxes where |sin|, |cos| stay below 1.
    """
    plant = _plant(name)
    _, region, inputs = CASES[name]
    for seed in range(SEEDS):
        rng = np.random.default_rng(100 + seed)
        box = _random_box(rng, region)
        u = inputs.sample(rng, 1)[0]
        hand = plant.growth_bound_matrix(u, box)
        derived = plant.derived_growth_bound_matrix(u, box)
        assert np.all(derived <= hand + (TIGHT_ENOUGH - 1.0) * np.abs(hand) + HAND_AGREEMENT)
        if name == "scots_vehicle":
            assert np.all(derived <= hand * (1 + HAND_AGREEMENT) + HAND_AGREEMENT)
        else:
            np.testing.assert_allclose(derived, hand, rtol=HAND_AGREEMENT, atol=HAND_AGREEMENT)
    if name == "scots_vehicle":  # over the whole heading range the two coincide
        whole = plant.state_box
        np.testing.assert_allclose(plant.derived_growth_bound_matrix([0.7, -0.4], whole),
                                   plant.growth_bound_matrix([0.7, -0.4], whole), rtol=1e-12)


def test_splitting_the_box_tightens_and_stays_sound():
    name = "cart_pole_sdf"
    plant = _plant(name)
    box = Box([-1, -np.pi, -2, -2], [1, np.pi, 2, 2])
    whole = plant.derived_growth_bound_matrix([3.0], box)
    pieces = plant.derived_growth_bound_matrix([3.0], box, splits=8)
    assert np.all(pieces <= whole) and pieces[2, 1] < 0.6 * whole[2, 1]
    X, U = _points(np.random.default_rng(0), box, Box([3.0], [3.0]), 20000)
    _assert_dominates(pieces, _sampled_jacobians(name, X, U), "splits")


def test_input_cell_bound_covers_every_value_in_the_cell():
    plant = Unicycle()
    box = Box([0, 0, 0.2], [1, 1, 0.4])
    cell = plant.derived_growth_bound_matrix(Box([0.5, -1], [1.5, 1]), box)
    values = [plant.derived_growth_bound_matrix([v, 0.0], box) for v in np.linspace(0.5, 1.5, 11)]
    assert np.all(cell >= np.max(values, axis=0))
    np.testing.assert_allclose(cell, values[-1], rtol=1e-12)  # |v| largest at the cell's end


def test_vectorized_matrices_equal_one_at_a_time():
    plant = _plant("acrobot_urdf")
    box = Box([-0.5, -0.5, -1, -1], [0.5, 0.5, 1, 1])
    inputs = np.linspace(-3, 3, 7)[:, None]
    together = plant.derived_growth_bound().matrices(inputs, inputs, box)
    for u, L in zip(inputs, together, strict=True):
        np.testing.assert_array_equal(L, plant.derived_growth_bound_matrix(u, box))


def _one_state_plant(f_of, name="test"):
    x, u = sym.MakeVectorVariable(2, "x"), sym.MakeVectorVariable(1, "u")
    return Plant.from_symbolic(x, u, f_of(x, u), state_names=("p", "q"), input_names=("a",),
                               input_box=Box([-1], [1]), name=name)


def test_piecewise_vector_field_names_the_entry_and_the_if_then_else():
    plant = _one_state_plant(lambda x, u: [x[1], sym.if_then_else(x[0] > 0, x[0], -x[0]) + u[0]])
    with pytest.raises(GrowthBoundError, match=r"D_1 f_2 \(d q' / d p\).*if_then_else") as info:
        plant.growth_bound_matrix([0.0], Box([-1, -1], [1, 1]))
    assert info.value.entry == (1, 0) and "if_then_else" in info.value.subexpression
    # the plant itself simulates, evaluates and differentiates fine
    np.testing.assert_allclose(plant.f([-2.0, 1.0], [0.5]), [1.0, 2.5])


def test_division_by_an_interval_containing_zero_names_the_entry_and_the_divisor():
    plant = _one_state_plant(lambda x, u: [x[1], u[0] / x[0]])
    with pytest.raises(GrowthBoundError, match=r"D_1 f_2.*division by an interval containing "
                                               r"0.*\(a / pow\(p, 2.0\)\)") as info:
        plant.growth_bound_matrix([1.0], Box([-1, -1], [1, 1]))
    assert info.value.entry == (1, 0)
    assert "bisections" in str(info.value) and "p in [" in str(info.value)
    # away from 0 the same plant has a bound: |d(u/p)/dp| = |u| / p^2 <= 1 / 0.25
    L = plant.growth_bound_matrix([1.0], Box([0.5, -1], [1, 1]))
    assert 4.0 <= L[1, 0] <= 4.0 * (1 + 1e-12)


def test_a_denominator_that_only_looks_like_it_vanishes_is_resolved_by_bisection():
    # 1 + x^2 - x^2 / 2 > 0, but interval arithmetic on [-2, 2] gives [1 - 2, 5] at first.
    plant = _one_state_plant(lambda x, u: [x[1], u[0] / (1.0 + x[0] ** 2 - 0.5 * x[0] ** 2
                                                       * sym.cos(0.0 * x[1]))])
    L = plant.growth_bound_matrix([1.0], Box([-2, -1], [2, 1]))
    assert np.isfinite(L).all()


def test_unbounded_entries_and_boxes_give_clear_errors():
    plant = _one_state_plant(lambda x, u: [x[1] ** 2, sym.sin(x[0]) + u[0]])
    with pytest.raises(GrowthBoundError, match=r"D_2 f_1.*unbounded"):
        plant.growth_bound_matrix([0.0], Box([-1, -np.inf], [1, np.inf]))
    # an unbounded angle is fine: |cos| <= 1 everywhere
    L = plant.growth_bound_matrix([0.0], Box([-np.inf, -1], [np.inf, 1]))
    np.testing.assert_allclose(L, [[0, 2], [1, 0]], rtol=1e-12)
    with pytest.raises(ValueError, match="needs a state_box"):
        plant.growth_bound_matrix([0.0])


def test_domain_errors_of_other_functions_name_them():
    cases = {
        "sqrt": lambda x, u: [x[1], sym.sqrt(x[0]) + u[0]],
        "log": lambda x, u: [x[1], sym.log(x[0] + 1.0) * u[0]],
        "tan": lambda x, u: [x[1], sym.tan(2.0 * x[0])],
        "asin": lambda x, u: [x[1], sym.asin(2.0 * x[0])],
    }
    for function, field in cases.items():
        plant = _one_state_plant(field, name=function)
        with pytest.raises(GrowthBoundError, match=function):
            plant.growth_bound_matrix([0.5], Box([-1, -1], [1, 1]))


def test_hand_bound_takes_values_not_cells():
    plant = Pendulum()
    box = Box([-1, -1], [1, 1])
    with pytest.raises(ValueError, match="derived_growth_bound_matrix"):
        plant.growth_bound_matrix(Box([0.0], [1.0]), box)
    np.testing.assert_array_equal(plant.growth_bound_matrix(Box([0.5], [0.5]), box),
                                  plant.growth_bound_matrix([0.5], box))


def test_abstract_plant_uses_the_derived_bound_when_the_plant_brings_none():
    """Same transitions for the pendulum with its hand L(u) and without (derived, equal)."""
    hand = Pendulum()
    x, u, f = hand.symbolic_dynamics
    derived = Plant.from_symbolic(x, u, f, state_names=hand.state_names,
                                  input_names=hand.input_names, input_box=hand.input_box)
    assert not derived.has_growth_bound
    grid = UniformGrid.from_box(Box([2.0, -1.0], [4.0, 1.0]), [0.05, 0.05])
    inputs = UniformGrid.from_box(hand.input_box, [1.0])
    options = PlantAbstractionOptions(AbstractionOptions(tau=0.05, substeps=5))
    counts = [abstract_plant(p, grid, inputs, options).num_transitions for p in (hand, derived)]
    assert counts[0] == counts[1] > 0


@pytest.mark.parametrize("name", sorted(CASES))
def test_the_symbolic_jacobian_equals_autodiff(name):
    """The Jacobian the bound is derived from, evaluated at points, equals AutoDiffXd's."""
    plant = _plant(name)
    _, region, inputs = CASES[name]
    bound = plant.derived_growth_bound()
    arguments = [f"x[{i}]" for i in range(plant.n)] + [f"u[{j}]" for j in range(plant.m)]
    arguments += ["u[0]"] if plant.m == 0 else []
    jacobian = compile_source(generate_source(bound.graph, bound.jacobian_nodes, arguments, "d"),
                              "d", NUMPY_NAMESPACE)
    rng = np.random.default_rng(7)
    for x, u in zip(region.sample(rng, 20), inputs.sample(rng, 20) if plant.m else
                    np.zeros((20, 0)), strict=True):
        A, _ = plant.jacobians(x, u)
        ours = np.zeros((plant.n, plant.n))
        for (i, j), value in zip(bound.entries, jacobian(x, u), strict=True):
            ours[i, j] = value
        np.testing.assert_allclose(ours, A, rtol=1e-9, atol=1e-9)
