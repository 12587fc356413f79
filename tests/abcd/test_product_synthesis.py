"""The product game against a brute-force game solver on a tiny 2-D integrator.

The brute force enumerates every post cell of every (cell, input) pair, builds the
product transitions (q, x) -> (delta(q, L(x')), x') explicitly and solves the games by
plain Bellman iteration (co-safe: V = 1 + min_u max V over the successors) and by
the nested set iteration of the Büchi condition -- nothing of the compiled scans,
the member sets or the level bookkeeping.
"""

import numpy as np
import pytest

import systems.abcd.kernels.product_game as product_game
from systems.abcd import (
    ANY,
    AbstractionOptions,
    Automaton,
    GrowthBound,
    Region,
    SynthesisOptions,
    UniformGrid,
    co_safe,
    compute_abstraction,
    recurrence,
    sequence,
    solve_reach,
    solve_specification,
)
from systems.abcd.product_synthesis import input_rank, product_table
from systems.box import Box
from systems.errors import DimensionError, ParameterError

W = np.array([0.03, 0.0])


@pytest.fixture(scope="module")
def tiny():
    """x' = u + w on [0, 1]^2, eta 1/7 (8 x 8 cells), 16 inputs, tau 0.15, |w_1| <= 0.03."""
    grid = UniformGrid.from_counts(Box([0.0, 0.0], [1.0, 1.0]), [8, 8])
    g = np.array([-1.0, -0.4, 0.4, 1.0])
    inputs = np.array([[a, b] for a in g for b in g])
    growth = GrowthBound(matrix=lambda u, box: np.zeros((2, 2)), disturbance_bound=W)
    return compute_abstraction(lambda X, U: U.copy(), grid, inputs, growth,
                               AbstractionOptions(tau=0.15))


A = Region("A", (Box([0.0, 0.7], [0.3, 1.0]),))
B = Region("B", (Box([0.7, 0.0], [1.0, 0.3]),))
C = Region("C", (Box([0.7, 0.7], [1.0, 1.0]),))
O = Region("O", (Box([0.4, 0.3], [0.6, 0.6]),), cover="meeting")
D = Region("D", (Box([0.0, 0.0], [0.2, 0.3]),))


def _product(a, spec):
    """Explicit successors: succ[(q, x, j)] = list of (q', x') (None for an unusable pair)."""
    labels = spec.cell_labels(a.grid, a.domain_cells)
    table = spec.automaton.successor_table(labels, spec.names)
    blocked = spec.avoid_mask(a.grid)[a.domain_cells] | a.avoid_cells
    succ = {}
    for x in range(a.num_cells):
        for j in range(a.num_inputs):
            post = a.post_cells(x, j)
            if post.size == 0 or not a.valid_pairs[x * a.num_inputs + j]:
                continue
            local = a.local_index(post)
            if np.any(local < 0):
                continue
            for q in range(spec.num_states):
                succ[(q, x, j)] = [(int(table[q, y]), int(y)) for y in local]
    return table, blocked, succ


def _brute_reach(a, spec, goal, allowed_states=None):
    """Bellman iteration: V(s) = 0 on goal, else 1 + min_u max V(s') (inf if unusable);
    states outside ``allowed_states`` (Q, D) never win."""
    _, blocked, succ = _product(a, spec)
    Q, D_, M = spec.num_states, a.num_cells, a.num_inputs
    inside = np.ones((Q, D_), dtype=bool) if allowed_states is None else allowed_states
    V = np.where(goal, 0.0, np.inf)
    V[:, blocked] = np.inf
    while True:
        new = V.copy()
        for q in range(Q):
            for x in range(D_):
                if goal[q, x] or blocked[x] or not inside[q, x]:
                    continue
                options = [max(V[s] for s in succ[(q, x, j)]) for j in range(M)
                           if (q, x, j) in succ]
                new[q, x] = 1 + min(options) if options else np.inf
        if np.array_equal(new, V):
            return V
        V = new


def _cpre(succ, Q, D_, M, target, blocked):
    out = np.zeros((Q, D_), dtype=bool)
    for q in range(Q):
        for x in range(D_):
            if not blocked[x]:
                out[q, x] = any(all(target[s] for s in succ[(q, x, j)])
                                for j in range(M) if (q, x, j) in succ)
    return out


def _brute_buchi(a, spec):
    """Nested sets: Z = nu Z. mu Y. (F n cpre(Z)) u cpre(Y)."""
    _, blocked, succ = _product(a, spec)
    Q, D_, M = spec.num_states, a.num_cells, a.num_inputs
    F = np.repeat(spec.automaton.accepting_mask()[:, None], D_, axis=1)
    Z = np.repeat(~blocked[None, :], Q, axis=0)
    while True:
        T = F & _cpre(succ, Q, D_, M, Z, blocked)
        Y = np.zeros_like(Z)
        while True:
            Y_new = T | _cpre(succ, Q, D_, M, Y, blocked)
            if np.array_equal(Y_new, Y):
                break
            Y = Y_new
        if np.array_equal(Y, Z):
            return Z
        Z = Y


def _general_automaton():
    """Reach A, then B; entering D before A is fatal (trap 3); C before A also counts as A."""
    return Automaton(4, 0, (2,), ((0, "D", 3), (0, "A", 1), (0, "C", 1), (1, "B", 2)))


@pytest.mark.parametrize("make", [
    lambda: sequence([A, B], avoid=[O]),
    lambda: sequence([B, C, A], avoid=[O]),
    lambda: co_safe(_general_automaton(), [A, B, C, D], avoid=[O], description="dfa"),
])
def test_co_safe_values_match_brute_force(tiny, make):
    spec = make()
    result = solve_specification(tiny, spec)
    accepting = spec.automaton.accepting_mask()
    goal = np.repeat(accepting[:, None], tiny.num_cells, axis=1)
    V = _brute_reach(tiny, spec, goal)
    np.testing.assert_array_equal(result.winning, np.isfinite(V))
    np.testing.assert_array_equal(result.value, np.where(np.isfinite(V), V, -1))
    assert result.num_initial_winning > 0
    assert result.value.max() >= 6  # the sequence takes a real detour, not one step
    # The chosen input attains the value: every successor has a smaller value.
    _, _, succ = _product(tiny, spec)
    for q, x in zip(*np.nonzero(result.winning & (result.value > 0)), strict=True):
        worst = max(V[s] for s in succ[(q, x, int(result.input_index[q, x]))])
        assert worst == result.value[q, x] - 1


@pytest.mark.parametrize("regions", [[A, B], [A, B, C], [C]])
def test_recurrence_winning_set_matches_brute_force(tiny, regions):
    spec = recurrence(regions, avoid=[O])
    result = solve_specification(tiny, spec)
    W_ = _brute_buchi(tiny, spec)
    np.testing.assert_array_equal(result.winning, W_)
    assert result.num_initial_winning > 0
    # Values: worst-case samples to T = F n cpre(W), inside W.
    _, blocked, succ_all = _product(tiny, spec)
    F = np.repeat(spec.automaton.accepting_mask()[:, None], tiny.num_cells, axis=1)
    T = F & _cpre(succ_all, spec.num_states, tiny.num_cells, tiny.num_inputs, W_, blocked)
    V = _brute_reach(tiny, spec, T, W_)
    np.testing.assert_array_equal(result.value, np.where(np.isfinite(V), V, -1))
    # From an accepting winning state the chosen input keeps every successor winning.
    _, _, succ = _product(tiny, spec)
    for q, x in zip(*np.nonzero(result.winning), strict=True):
        successors = succ[(q, x, int(result.input_index[q, x]))]
        assert all(result.winning[s] for s in successors)
        if result.value[q, x] > 0:
            assert max(result.value[s] for s in successors) < result.value[q, x]


def test_recurrence_loses_where_the_regions_are_walled_apart(tiny):
    # A wall from bottom to top: C (right) can be reached from the right, A and C never both.
    wall = Region("wall", (Box([0.45, 0.0], [0.55, 1.0]),), cover="meeting")
    once = solve_specification(tiny, sequence([C], avoid=[wall]))
    often = recurrence([A, C], avoid=[wall])
    r = solve_specification(tiny, often)
    assert once.num_initial_winning > 0
    assert r.num_initial_winning == 0
    np.testing.assert_array_equal(r.winning, _brute_buchi(tiny, often))
    right = recurrence([C, B], avoid=[wall])  # both on the right: wins there
    assert solve_specification(tiny, right).num_initial_winning > 0


def test_product_safety_is_the_greatest_fixed_point(tiny):
    # Stay out of O; once A was seen (q = 1), stay in one row of cells, which no post (two
    # cells wide) can: A becomes a trap, the rest can keep clear of it.
    spec = co_safe(Automaton(2, 0, (1,), ((0, "A", 1),)), [A, D], avoid=[O])
    table = product_table(tiny, spec)
    blocked = np.repeat((spec.avoid_mask(tiny.grid)[tiny.domain_cells] | tiny.avoid_cells)[None],
                        2, axis=0)
    game = product_game.ProductGame(tiny, table, blocked, input_rank(SynthesisOptions(), 16))
    keep = ~blocked
    row = Region("row", (Box([0.0, 0.5], [1.0, 0.65]),)).cell_mask(tiny.grid)
    keep[1] &= row[tiny.domain_cells]
    won, allowed, _ = product_game.safe(game, keep)
    _, blocked_cells, succ = _product(tiny, spec)
    Z = keep.copy()
    while True:
        Z_new = Z & _cpre(succ, 2, tiny.num_cells, tiny.num_inputs, Z, blocked_cells)
        if np.array_equal(Z_new, Z):
            break
        Z = Z_new
    np.testing.assert_array_equal(won, Z)
    assert not won[1].any() and 0 < won[0].sum() < keep[0].sum()
    for q, x, j in zip(*np.nonzero(allowed), strict=True):
        assert all(Z[s] for s in succ[(q, x, j)])


def test_one_region_sequence_is_plain_reach_avoid(tiny):
    spec = sequence([B], avoid=[O])
    result = solve_specification(tiny, spec)
    plain = solve_reach(tiny, B.cell_mask(tiny.grid), avoid=O.cell_mask(tiny.grid))
    won0 = result.initial_winning
    np.testing.assert_array_equal(won0, plain.winning)
    q0 = result.next_state[0]
    np.testing.assert_array_equal(result.value[q0, np.arange(tiny.num_cells)], plain.value)


def test_input_cost_breaks_ties_as_plain_synthesis(tiny):
    cost = np.linalg.norm(tiny.inputs, axis=1)
    spec = sequence([B], avoid=[O])
    options = SynthesisOptions(input_cost=cost)
    result = solve_specification(tiny, spec, options)
    plain = solve_reach(tiny, B.cell_mask(tiny.grid), avoid=O.cell_mask(tiny.grid),
                        options=options)
    q0 = result.next_state[0]
    mine = result.input_index[q0, np.arange(tiny.num_cells)]
    moving = plain.value > 0
    np.testing.assert_array_equal(mine[moving], plain.input_index[moving])


def test_bad_specifications_are_refused(tiny):
    with pytest.raises(ParameterError, match="not given"):
        co_safe(Automaton(2, 0, (1,), ((0, "Z", 1),)), [A])
    with pytest.raises(ParameterError, match="accepting"):
        Automaton(2, 0, (), ((0, "A", 1),))
    with pytest.raises(ParameterError, match="repeat"):
        co_safe(Automaton(2, 0, (1,), ((0, "A", 1),)), [A, A])
    everywhere = Region("all", (Box([-1.0, -1.0], [2.0, 2.0]),), cover="meeting")
    with pytest.raises(ParameterError, match="avoided"):
        solve_specification(tiny, sequence([A], avoid=[everywhere]))
    with pytest.raises(DimensionError):
        Region("bad", cells=np.zeros(3, dtype=bool), grid=tiny.grid)
    with pytest.raises(DimensionError, match="input_cost"):
        solve_specification(tiny, sequence([A]), SynthesisOptions(input_cost=np.ones(3)))


def test_any_edge_and_priority():
    automaton = Automaton(3, 0, (2,), ((0, "A", 1), (0, ANY, 2), (1, "B", 2)))
    labels = np.array([[True, False], [False, True], [False, False]])
    table = automaton.successor_table(labels, ("A", "B"))
    assert table[0].tolist() == [1, 2, 2]  # A first, then the otherwise edge
    assert table[1].tolist() == [1, 2, 1]  # no edge fires: q stays
    assert automaton.run(labels[[2, 0, 1]], ("A", "B")).tolist() == [2, 2, 2]
