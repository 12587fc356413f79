"""Reach, reach-avoid and safety on hand-checked systems; closed-loop guarantees by simulation."""

import numpy as np
import pytest

from systems.abcd import (
    AbstractionOptions,
    Controller,
    GrowthBound,
    PlantAbstractionOptions,
    SynthesisOptions,
    UniformGrid,
    abstract_plant,
    compute_abstraction,
    solve_reach,
    solve_reach_stay,
    solve_safe,
)
from systems.abcd.catalog import unicycle_reference
from systems.abcd.memory import synthesis_bytes
from systems.abcd.successor import rk4_flow
from systems.abcd.tube import TubeOptions, build_tube
from systems.box import Box
from systems.errors import DimensionError, MemoryLimitError, ParameterError, ParameterTypeError
from systems.plants import Unicycle
from tests.abcd.conftest import line_field


def test_line_reach_values_by_hand(line_abstraction):
    target = np.zeros(11, dtype=bool)
    target[[9, 10]] = True
    r = solve_reach(line_abstraction, target)
    # Only u = +1 (post {k+1, k+2}) makes progress: V(k) = 9 - k below the goal.
    assert np.flatnonzero(r.winning).tolist() == list(range(11))
    assert r.value.tolist() == [9 - k for k in range(9)] + [0, 0]
    assert r.input_index[:9].tolist() == [2] * 9
    assert r.input_index[9:].tolist() == [-1, -1]


def test_line_reach_avoid_cannot_jump_an_obstacle(line_abstraction):
    target = np.zeros(11, dtype=bool)
    target[[9, 10]] = True
    avoid = np.zeros(11, dtype=bool)
    avoid[5] = True
    r = solve_reach(line_abstraction, target, avoid=avoid)
    # Posts are two cells wide and move by 1.5 cells: every path from below 5 meets cell 5.
    assert np.flatnonzero(r.winning).tolist() == [6, 7, 8, 9, 10]
    assert r.specification == "reach_avoid"


def test_line_safety_is_the_greatest_fixed_point(line_abstraction):
    safe = np.zeros(11, dtype=bool)
    safe[3:8] = True
    r = solve_safe(line_abstraction, safe)
    assert np.flatnonzero(r.winning).tolist() == [3, 4, 5, 6, 7]
    assert r.allowed[3].tolist() == [False, False, True]
    assert r.allowed[5].tolist() == [True, True, True]
    assert r.allowed[7].tolist() == [True, False, False]
    small = np.zeros(11, dtype=bool)
    small[[3, 4]] = True
    assert not solve_safe(line_abstraction, small).winning.any()


def test_periodic_line_wraps_around():
    grid = UniformGrid.from_box(Box([0.0], [1.0]), [0.1], periodic=[True])
    growth = GrowthBound(matrix=lambda u, box: np.zeros((1, 1)))
    a = compute_abstraction(line_field, grid, np.array([[1.0]]), growth,
                            AbstractionOptions(tau=0.125))
    assert a.post_cells(9, 0).tolist() == [0, 1]
    target = np.zeros(10, dtype=bool)
    target[[0, 1]] = True
    r = solve_reach(a, target)
    assert r.winning.all()
    assert r.value[9] == 1 and r.value[8] == 2 and r.value[2] == 8


def test_empty_or_outside_goal_raises(line_abstraction):
    grid = line_abstraction.grid
    outside = grid.cells_inside(Box([2.0], [3.0]))
    with pytest.raises(ParameterError, match="target holds no domain cell"):
        solve_reach(line_abstraction, outside)


def _simulate_controller(plant, controller, x0, w_bound, steps, rng, substeps=20):
    """Sample-and-hold closed loop in numpy: states at every sample (steps + 1, N, n)."""
    xs = [x0]
    x = x0.copy()
    for _ in range(steps):
        u, status, _ = controller.lookup(x)
        u = np.where(np.isnan(u), 0.0, u)
        w = rng.uniform(-1, 1, size=x.shape) * w_bound

        def f(X, U, w=w):
            return plant.f_batch(X, U) + w

        x = rk4_flow(f, x, u, controller.tau, substeps)
        xs.append(x)
    return np.array(xs)


def test_unicycle_tube_controller_keeps_every_winning_cell_in_the_tube():
    plant = Unicycle()
    reference = unicycle_reference(1.0, 1.03)
    tube = build_tube(reference, TubeOptions(eta=[0.025, 0.025, 0.03], radius_cells=[7, 7, 7],
                                             node_spacing=0.1))
    w = np.array([0.0, 0.025, 0.025])
    a = abstract_plant(plant, tube.grid, UniformGrid.from_box(plant.input_box, [0.6, 0.6]),
                       PlantAbstractionOptions(AbstractionOptions(tau=0.1), disturbance_bound=w),
                       domain=tube.domain)
    r = solve_reach(a, tube.goal)
    c = Controller.from_synthesis(a, r)
    assert c.winning_index(reference.states[:, :1].T)[0] >= 0
    x0 = c.grid.centers(c.cells)
    v0 = c.lookup(x0)[2]
    xs = _simulate_controller(plant, c, x0, w, int(v0.max()), np.random.default_rng(7))
    in_tube = np.array([tube.contains(x) for x in xs])
    in_goal = np.array([tube.goal[np.maximum(tube.grid.point_to_flat(x), 0)]
                        & (tube.grid.point_to_flat(x) >= 0) for x in xs])
    first_goal = np.argmax(in_goal, axis=0)
    for i in range(x0.shape[0]):
        assert in_goal[:, i].any(), f"run {i} never reached the goal"
        assert first_goal[i] <= v0[i]
        assert in_tube[: first_goal[i] + 1, i].all(), f"run {i} left the tube"


def test_reach_avoid_and_safety_closed_loops_on_a_2d_integrator():
    def field(X, U):
        return U.copy()

    grid = UniformGrid.from_box(Box([0.0, 0.0], [2.0, 2.0]), [0.1, 0.1])
    inputs = UniformGrid.from_box(Box([-1.0, -1.0], [1.0, 1.0]), [1.0, 1.0]).centers()
    growth = GrowthBound(matrix=lambda u, box: np.zeros((2, 2)),
                         disturbance_bound=np.array([0.05, 0.05]))
    avoid = grid.cells_meeting(Box([0.6, 0.0], [0.8, 1.4]))
    a = compute_abstraction(field, grid, inputs, growth, AbstractionOptions(tau=0.15),
                            avoid=avoid)
    target = grid.cells_inside(Box([1.5, 0.0], [2.0, 0.5]))
    c = Controller.from_synthesis(a, solve_reach(a, target, avoid=avoid))
    assert c.num_winning > 100
    rng = np.random.default_rng(8)

    class Line:
        m = 2

        @staticmethod
        def f_batch(X, U):
            return field(X, U)

    x0 = grid.centers(c.cells)
    v0 = c.lookup(x0)[2]
    xs = _simulate_controller(Line, c, x0, np.array([0.05, 0.05]), int(v0.max()), rng)
    for x in xs:
        flat = grid.point_to_flat(x)
        assert np.all(flat >= 0) and not np.any(avoid[flat])
    reached = np.array([target[np.maximum(grid.point_to_flat(x), 0)] for x in xs]).any(axis=0)
    assert reached.all()
    safe = grid.cells_inside(Box([0.2, 0.2], [1.8, 1.8]))
    s = solve_safe(a, safe)
    sc = Controller.from_synthesis(a, s)
    x = grid.centers(sc.cells)
    for _ in range(30):
        pos = sc.winning_index(x)
        assert np.all(pos >= 0)
        choices = np.array([rng.choice(np.flatnonzero(sc.allowed[p])) for p in pos])
        x = rk4_flow(field, x, inputs[choices] + rng.uniform(-0.05, 0.05, size=x.shape) * 0,
                     0.15, 5) + 0.15 * rng.uniform(-0.05, 0.05, size=x.shape)
        assert np.all(safe[grid.point_to_flat(x)])


def _naive_values(a, target, avoid):
    """Eq. 4.1.26-4.1.27 by brute force over explicit post sets (independent of boxcount)."""
    D, M = a.num_cells, a.num_inputs
    posts = [[set(a.post_cells(i, j).tolist()) for j in range(M)] for i in range(D)]
    flat = a.domain_cells
    value = np.where(target & ~avoid, 0, -1)
    level = 0
    while True:
        won = {int(flat[i]) for i in np.flatnonzero(value >= 0)}
        level += 1
        new = [i for i in range(D) if value[i] < 0 and not avoid[i]
               and any(p and p <= won for p in posts[i])]
        if not new:
            return value
        value[new] = level


def _naive_safe(a, safe):
    D, M = a.num_cells, a.num_inputs
    posts = [[set(a.post_cells(i, j).tolist()) for j in range(M)] for i in range(D)]
    keep = safe.copy()
    while True:
        kept = {int(a.domain_cells[i]) for i in np.flatnonzero(keep)}
        drop = [i for i in np.flatnonzero(keep) if not any(p and p <= kept for p in posts[i])]
        if not drop:
            return keep
        keep[drop] = False


@pytest.mark.parametrize("periodic", [False, True])
def test_fast_fixed_points_match_brute_force(periodic):
    def field(X, U):
        return np.stack([U[:, 0], 0.5 * np.sin(X[:, 0]) + U[:, 1]], axis=1)

    grid = UniformGrid.from_box(Box([0.0, -1.0], [2 * np.pi, 1.0]), [2 * np.pi / 24, 0.1],
                                periodic=[periodic, False])
    inputs = UniformGrid.from_box(Box([-1.0, -1.0], [1.0, 1.0]), [1.0, 1.0]).centers()
    growth = GrowthBound(matrix=lambda u, box: np.array([[0.0, 0.0], [0.5, 0.0]]),
                         disturbance_bound=np.array([0.02, 0.02]))
    rng = np.random.default_rng(11)
    domain = rng.uniform(size=grid.num_cells) > 0.08
    a = compute_abstraction(field, grid, inputs, growth, AbstractionOptions(tau=0.3),
                            domain=domain)
    target = grid.cells_inside(Box([2.5, -0.3], [3.5, 0.3]))[a.domain_cells]
    avoid = grid.cells_meeting(Box([4.5, -1.0], [4.8, 0.5]))[a.domain_cells]
    r = solve_reach(a, target, avoid=avoid)
    np.testing.assert_array_equal(r.value, _naive_values(a, target, avoid))
    assert r.num_winning > 20
    safe = grid.cells_inside(Box([0.5, -0.8], [5.5, 0.8]))[a.domain_cells]
    np.testing.assert_array_equal(solve_safe(a, safe).winning, _naive_safe(a, safe))


def _planar_double_integrator(X, U):
    """px' = vx, py' = vy, vx' = ux, vy' = uy (state order px, py, vx, vy)."""
    out = np.empty_like(X)
    out[:, :2] = X[:, 2:]
    out[:, 2:] = U
    return out


@pytest.mark.slow
def test_4d_double_integrator_with_the_reported_strides_is_sound():
    """Issue 9.1: strides [1, 89, 1691, 49039]; uint16 extents times strides wrapped silently.

    On the old code this grid gave 212,072 "winning" cells of which sampled exact
    successors left the winning set or failed to lower the value (131 of 300).
    """
    grid = UniformGrid.from_box(Box([0, 0, -1.4, -0.5], [8.8, 1.8, 1.4, 0.5]),
                                [0.1, 0.1, 0.1, 0.25])
    assert grid.strides.tolist() == [1, 89, 1691, 49039]
    inputs = UniformGrid.from_box(Box([-1, -1], [1, 1]), [1, 1]).centers()
    L = np.zeros((4, 4))
    L[0, 2] = L[1, 3] = 1.0
    a = compute_abstraction(_planar_double_integrator, grid, inputs,
                            GrowthBound(matrix=lambda u, box: L), AbstractionOptions(tau=0.3))
    r = solve_reach(a, grid.cells_inside(Box([7.5, 0.5, -0.5, -0.5], [8.5, 1.5, 0.5, 0.5])))
    c = Controller.from_synthesis(a, r)
    rng = np.random.default_rng(0)
    cells = rng.choice(c.cells[c.value > 0], 300)
    x = grid.centers(cells) + rng.uniform(-0.5, 0.5, size=(300, 4)) * grid.eta
    u, _, v = c.lookup(x)
    x1 = rk4_flow(_planar_double_integrator, x, u, 0.3, 100)  # exact for this system
    _, status, v1 = c.lookup(x1)
    assert np.count_nonzero(status < 0) == 0
    assert np.count_nonzero(v1 >= v) == 0
    assert r.num_winning < 150_000  # the sound fixed point (87,873 here), not 212,072


def test_reach_and_stay_keeps_the_state_in_the_goal(line_abstraction):
    target = np.zeros(11, dtype=bool)
    target[[4, 5, 6]] = True
    r = solve_reach_stay(line_abstraction, target)
    assert r.specification == "reach_stay"
    # Posts: u = -1 -> {k-2, k-1}, u = 0 -> {k-1, k, k+1}, u = +1 -> {k+1, k+2}.
    assert np.flatnonzero(r.value == 0).tolist() == [4, 5, 6]
    assert r.allowed[4].tolist() == [False, False, True]
    assert r.allowed[5].tolist() == [False, True, False]
    assert r.allowed[6].tolist() == [True, False, False]
    assert r.input_index[[4, 5, 6]].tolist() == [2, 1, 0]
    reach = solve_reach(line_abstraction, target)
    assert reach.input_index[5] == -1  # a reach controller needs no input there
    c = Controller.from_synthesis(line_abstraction, r)
    u, status, value = c.lookup(np.array([[0.5]]))
    assert status[0] == 1 and u[0, 0] == 0.0 and value[0] == 0
    # From every winning cell: reach the kept goal within V samples, then stay there.
    for cell in np.flatnonzero(r.winning):
        k, steps = cell, 0
        while r.value[k] > 0:
            post = line_abstraction.post_cells(k, r.input_index[k])
            assert np.all(r.winning[post]) and np.all(r.value[post] < r.value[k])
            k, steps = int(post.max()), steps + 1
        assert steps <= r.value[cell]
        post = line_abstraction.post_cells(k, r.input_index[k])
        assert np.all(r.value[post] == 0)


def test_reach_and_stay_refuses_a_goal_that_cannot_be_kept(line_abstraction):
    target = np.zeros(11, dtype=bool)
    target[[4, 5]] = True  # no input keeps 4 or 5 inside {4, 5}
    with pytest.raises(ParameterError, match="no cell of the target can be kept"):
        solve_reach_stay(line_abstraction, target)


def test_synthesis_options_and_memory_are_checked(line_abstraction):
    with pytest.raises(ParameterError, match="input_cost"):
        SynthesisOptions(input_cost=np.array([1.0, np.nan, 0.0]))
    with pytest.raises(ParameterTypeError, match="chunk_pairs"):
        SynthesisOptions(chunk_pairs=2.5)
    with pytest.raises(ParameterError, match="memory_limit_bytes"):
        SynthesisOptions(memory_limit_bytes=-1)
    target = np.zeros(11, dtype=bool)
    target[10] = True
    with pytest.raises(DimensionError, match="one finite value per input"):
        solve_reach(line_abstraction, target, options=SynthesisOptions(input_cost=np.ones(2)))
    with pytest.raises(MemoryLimitError, match="synthesis on 11 cells x 3 inputs") as info:
        solve_reach(line_abstraction, target, options=SynthesisOptions(memory_limit_bytes=100))
    assert info.value.required_bytes > 100
    with pytest.raises(ParameterTypeError, match="abstraction"):
        solve_safe("not an abstraction", target)


def test_small_chunks_give_the_same_fixed_points():
    grid = UniformGrid.from_box(Box([0.0, 0.0], [2.0, 2.0]), [0.1, 0.1])
    inputs = UniformGrid.from_box(Box([-1.0, -1.0], [1.0, 1.0]), [1.0, 1.0]).centers()
    growth = GrowthBound(matrix=lambda u, box: np.zeros((2, 2)),
                         disturbance_bound=np.array([0.05, 0.05]))
    a = compute_abstraction(lambda X, U: U.copy(), grid, inputs, growth,
                            AbstractionOptions(tau=0.15))
    target = grid.cells_inside(Box([1.5, 0.0], [2.0, 0.5]))
    whole, chunked = (solve_reach(a, target, options=SynthesisOptions(chunk_pairs=c))
                      for c in (1 << 20, 7))
    np.testing.assert_array_equal(whole.value, chunked.value)
    np.testing.assert_array_equal(whole.input_index, chunked.input_index)
    safe = grid.cells_inside(Box([0.2, 0.2], [1.8, 1.8]))
    np.testing.assert_array_equal(solve_safe(a, safe).allowed,
                                  solve_safe(a, safe, SynthesisOptions(chunk_pairs=5)).allowed)


@pytest.mark.parametrize("n, counts", [(2, [120, 100]), (3, [30, 30, 25]), (4, [10, 11, 12, 9])])
def test_the_synthesis_estimate_bounds_the_measured_peak(n, counts):
    import tracemalloc


    grid = UniformGrid(np.zeros(n), np.full(n, 0.1), counts, (False,) * n)
    inputs = np.vstack([np.zeros(n), np.eye(n), -np.eye(n)])  # rest, and +-1 along each axis
    growth = GrowthBound(matrix=lambda u, box: -0.2 * np.eye(n),
                         disturbance_bound=np.full(n, 0.01))
    center = grid.origin + 0.5 * (grid.counts - 1) * grid.eta
    a = compute_abstraction(lambda X, U: -0.2 * (X - center) + 0.3 * U, grid, inputs, growth,
                            AbstractionOptions(tau=0.3))
    target = grid.cells_inside(Box(center - 0.25, center + 0.25))
    for solve, safety in ((lambda: solve_reach(a, target), False),
                          (lambda: solve_safe(a, grid.cells_inside(Box(center - 1, center + 1))),
                           True)):
        tracemalloc.start()
        result = solve()
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        estimate = synthesis_bytes(a.num_cells, a.num_inputs, n, grid.counts, grid.periodic,
                                   chunk_pairs=1 << 20, safety=safety)
        assert result.num_winning > 0
        assert peak <= estimate
