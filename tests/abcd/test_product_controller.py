"""The automaton-carrying controller: plain data, the LeafSystem keeping q, the run check."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from systems.abcd import (
    AbstractionOptions,
    Automaton,
    GrowthBound,
    LookupControllerOptions,
    ProductController,
    ProductLookupController,
    Region,
    UniformGrid,
    co_safe,
    compute_abstraction,
    recurrence,
    sequence,
    solve_specification,
    verify_controller,
)
from systems.abcd.specification_check import check_run
from systems.abcd.verify_specification import (
    SpecificationVerificationOptions,
    verify_specification,
)
from systems.box import Box
from systems.errors import FileFormatError, OutsideDomainError, ParameterError
from systems.plants.plant import Plant

TAU = 0.125
W = np.array([0.05, 0.05])


def _field(x, u):
    return [u[0], u[1]]


def _no_growth(u, box):
    return np.zeros((2, 2))


def integrator_plant() -> Plant:
    return Plant("integrator_2d", _field, ("x", "y"), ("vx", "vy"), Box([-1.0, -1.0],
                 [1.0, 1.0]), Box([0.0, 0.0], [1.0, 1.0]), growth_bound=_no_growth)


A = Region("A", (Box([0.0, 0.7], [0.3, 1.0]),))
B = Region("B", (Box([0.7, 0.0], [1.0, 0.3]),))
O = Region("O", (Box([0.4, 0.3], [0.6, 0.7]),), cover="meeting")
_GRID = UniformGrid.from_box(Box([0.0, 0.0], [1.0, 1.0]), [0.1, 0.1])


@pytest.fixture(scope="module")
def abstraction():
    grid = UniformGrid.from_box(Box([0.0, 0.0], [1.0, 1.0]), [0.1, 0.1])
    g = np.array([-1.0, -0.4, 0.4, 1.0])
    inputs = np.array([[a, b] for a in g for b in g])
    growth = GrowthBound(matrix=_no_growth, disturbance_bound=W)
    return compute_abstraction(lambda X, U: U.copy(), grid, inputs, growth,
                               AbstractionOptions(tau=TAU))


def _controller(abstraction, spec):
    return ProductController.from_synthesis(abstraction, solve_specification(abstraction, spec))


def test_controller_advances_its_automaton_on_cell_labels(abstraction):
    c = _controller(abstraction, sequence([A, B], avoid=[O]))
    in_a, in_b, free = np.array([[0.15, 0.85]]), np.array([[0.85, 0.15]]), np.array([[0.85,
                                                                                       0.85]])
    assert c.start(free).tolist() == [0]
    assert c.start(in_a).tolist() == [1]
    assert c.advance(1, free).tolist() == [1]  # no edge fires: q stays
    assert c.advance(1, in_b).tolist() == [2]
    assert c.advance(0, in_b).tolist() == [0]  # B before A does not count
    u, status, value = c.lookup(in_b, [2])
    assert status.tolist() == [1] and value.tolist() == [0]  # done: the goal input
    np.testing.assert_array_equal(u[0], c.goal_input)
    u, status, value = c.lookup(free, [0])
    assert status.tolist() == [0] and value[0] > c.lookup(free, [1])[2][0]
    assert c.lookup(np.array([[0.5, 0.5]]), [0])[1].tolist() == [-1]  # in the obstacle


def _run_constant(controller, x, t_end, options=None):
    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantVectorSource(np.asarray(x, dtype=float)))
    lookup = builder.AddSystem(ProductLookupController(controller, options))
    builder.Connect(source.get_output_port(0), lookup.get_input_port(0))
    q_log = LogVectorOutput(lookup.GetOutputPort("automaton_state"), builder,
                            publish_period=TAU / 2)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(t_end)
    return q_log.FindLog(simulator.get_context())


def test_leaf_system_reads_each_sample_once(abstraction):
    # Two regions with the same box: reading x0 twice at t = 0 would skip a state.
    A2 = Region("A2", A.boxes)
    c = _controller(abstraction, sequence([A, A2, B], avoid=[O]))
    log = _run_constant(c, [0.15, 0.85], 2.5 * TAU)
    q = log.data()[0]
    t = log.sample_times()
    # (A log at t = k tau is published before the update at k tau.)
    assert np.all(q[t <= TAU + 1e-9] == 1.0)
    assert np.all(q[t > TAU + 1e-9] == 2.0)  # the second sample reads A2 (same box)


def test_leaf_system_outside_raises_or_holds(abstraction):
    c = _controller(abstraction, sequence([A, B], avoid=[O]))
    with pytest.raises(OutsideDomainError, match="outside the winning product states"):
        _run_constant(c, [0.5, 0.5], TAU, LookupControllerOptions(on_outside="raise"))
    log = _run_constant(c, [0.5, 0.5], TAU, LookupControllerOptions(on_outside="hold"))
    assert np.all(log.data()[0] == -1.0)


def test_check_run_reads_boxes_in_order():
    spec = sequence([A, B], avoid=[O])
    path = np.array([[0.85, 0.15], [0.15, 0.85], [0.5, 0.9], [0.85, 0.15]])
    check = check_run(spec, path)
    assert check.first_acceptance == 3  # B before A does not count
    assert check.visits == (("A", 1), ("B", 3))
    assert check.meets(3) and not check.meets(2)
    crossing = np.array([[0.15, 0.85], [0.5, 0.5], [0.85, 0.15]])
    assert not check_run(spec, crossing).meets(10)
    patrol = recurrence([A, B])
    loops = np.array([[0.15, 0.85], [0.85, 0.15], [0.5, 0.9], [0.15, 0.85], [0.85, 0.15],
                      [0.5, 0.9]])
    check = check_run(patrol, loops)
    assert check.acceptances.tolist() == [1, 4]
    assert check.meets(1, 3) and not check.meets(1, 2)  # the 2nd round due by sample 3
    assert not check_run(patrol, loops[:5]).meets(0, 3)  # the first acceptance is late
    longer = np.vstack([loops, loops[2:3].repeat(4, axis=0)])  # idles 4 samples at the end
    assert not check_run(patrol, longer).meets(1, 3)  # a 3rd round was due by sample 7
    # A general automaton (no order) is run on the box labels: B before A is fatal here.
    trap = co_safe(Automaton(4, 0, (2,), ((0, "B", 3), (0, "A", 1), (1, "B", 2))), [A, B])
    assert check_run(trap, path).rounds == 0
    assert check_run(trap, path[1:]).first_acceptance == 2
    # Regions given as cells are read on their closed cells.
    cells = Region("cells", cells=A.cell_mask(_GRID), grid=_GRID)
    assert cells.contains(np.array([[0.15, 0.85], [0.5, 0.5]])).tolist() == [True, False]


@pytest.mark.parametrize("make", [lambda: sequence([A, B], avoid=[O]),
                                  lambda: recurrence([A, B], avoid=[O])])
def test_verify_specification_passes_the_synthesized_and_catches_a_broken_one(abstraction,
                                                                            make):
    spec = make()
    plant = integrator_plant()
    c = _controller(abstraction, spec)
    ok = verify_specification(plant, c, spec, 40, W, rng=np.random.default_rng(1))
    assert ok.passed, ok.summary()
    assert ok.fewest_rounds >= (1 if spec.condition == "co_safe" else 3)
    # A controller that forgets where it is in the automaton never finishes the task.
    stuck = ProductController(**{**vars(c), "next_state": np.full_like(c.next_state,
                                                                       c.initial_state)})
    broken = verify_specification(plant, stuck, spec, 30, W, rng=np.random.default_rng(1))
    assert broken.failed == 30
    # Disturbances beyond the abstraction's bound are caught too, on some runs.
    strong = verify_specification(plant, c, spec, 30, 20 * W, rng=np.random.default_rng(1),
                                  options=SpecificationVerificationOptions(horizon=40))
    assert strong.failed > 0


def test_verify_controller_checks_the_specification_of_a_product_controller(abstraction):
    spec = sequence([A, B], avoid=[O])
    c = _controller(abstraction, spec)
    result = verify_controller(integrator_plant(), abstraction, c, 20, W, specification=spec)
    assert result.passed and result.runs == 20
    with pytest.raises(ParameterError, match="specification="):
        verify_controller(integrator_plant(), abstraction, c, 20, W)
    with pytest.raises(ParameterError, match="not the controller's"):
        verify_specification(integrator_plant(), c, recurrence([A, B]), 5)


def test_save_load_round_trip_and_a_damaged_file_is_refused(abstraction, tmp_path):
    c = _controller(abstraction, recurrence([A, B], avoid=[O]))
    path = c.save(tmp_path / "patrol")
    back = ProductController.load(path)
    for name in ("cells", "next_state", "value", "input_index", "accepting", "goal_input"):
        np.testing.assert_array_equal(getattr(back, name), getattr(c, name))
    assert (back.condition, back.initial_state, back.tau) == (c.condition, c.initial_state,
                                                              c.tau)
    points = np.array([[0.15, 0.85], [0.85, 0.85], [0.3, 0.2]])
    q = c.start(points)
    np.testing.assert_array_equal(back.lookup(points, q)[0], c.lookup(points, q)[0])
    broken = dict(np.load(path))
    broken["next_state"] = broken["next_state"] + 5  # successors outside the automaton
    np.savez(tmp_path / "broken.npz", **broken)
    with pytest.raises(FileFormatError, match="next_state"):
        ProductController.load(tmp_path / "broken.npz")
