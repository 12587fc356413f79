"""verify_controller: it finds broken controllers, and finds none in sound ones (property tests).

The property tests are seeded loops over random linear systems with drag,
x' = A x + B u + w, in 1 to 5 dimensions: every permutation of the dimension
order (n <= 4; a seeded sample of them for n = 5), periodic dimensions and
not, with and without disturbance, and grids whose largest stride exceeds
2^16 and 2^31 / (cells per post). Each synthesized controller must give
0 violations, checked against the fine, independent integration.
"""

import itertools

import numpy as np
import pytest

from systems.abcd import (
    AbstractionOptions,
    Controller,
    PlantAbstractionOptions,
    UniformGrid,
    VerificationOptions,
    abstract_plant,
    solve_reach,
    solve_reach_stay,
    solve_safe,
    verify_controller,
)
from systems.box import Box
from systems.errors import DimensionError, IdentityMismatchError
from systems.plants.plant import Plant

SAMPLES = 300
"""Points verified per controller in the property loops."""


def linear_plant(A, B, center=None, name="linear"):
    """x' = A (x - center) + B u as a Plant, with its exact growth bound (L_ij = |A_ij|, i != j)."""
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    n, m = B.shape
    c = np.zeros(n) if center is None else np.asarray(center, dtype=float)
    L = np.abs(A)
    np.fill_diagonal(L, np.diag(A))

    def field(x, u):
        return [sum(A[i, j] * (x[j] - c[j]) for j in range(n) if A[i, j] != 0.0)
                + sum(B[i, k] * u[k] for k in range(m) if B[i, k] != 0.0) + 0.0 * x[0]
                for i in range(n)]

    return Plant(name, field, tuple(f"x{i}" for i in range(n)), tuple(f"u{k}" for k in range(m)),
                 Box(-np.ones(m), np.ones(m)), growth_bound=lambda u, box: L)


def random_system(n, rng, periodic):
    """Drag on every non-periodic state, random couplings; f ignores periodic states."""
    A = np.zeros((n, n))
    for i in range(n):
        if not periodic[i]:
            A[i, i] = -rng.uniform(0.6, 1.2)
        for j in range(n):
            if j != i and not periodic[j] and rng.uniform() < 0.4:
                A[i, j] = rng.uniform(-0.3, 0.3)
    m = 1 if n == 1 else 2
    B = np.zeros((n, m))
    B[rng.permutation(n)[:m], np.arange(m)] = rng.uniform(0.6, 1.0, size=m)
    return A, B


def permuted(A, B, order):
    P = np.eye(len(order))[list(order)]
    return P @ A @ P.T, P @ B


def _run_case(A, B, eta, counts, periodic, w, rng, specification="reach"):
    """Abstraction + synthesis + verification of one random case; returns the result (or None).

    The grid's centres are the multiples of eta; the goal is the 3 cells around 0 in every
    non-periodic dimension (all of a periodic one), the safe set the inner 80 %.
    """
    eta, periodic = np.asarray(eta), np.asarray(periodic)
    plant = linear_plant(A, B)
    half = 0.5 * eta * np.asarray(counts)
    grid = UniformGrid.from_box(Box(-half, half), eta, periodic=periodic)
    input_grid = UniformGrid.from_box(plant.input_box, [1.0] * plant.m)
    options = PlantAbstractionOptions(AbstractionOptions(tau=0.3, substeps=5),
                                      disturbance_bound=w)
    a = abstract_plant(plant, grid, input_grid, options)
    if specification == "safe":
        goal = grid.cells_inside(Box(np.where(periodic, -half, -0.8 * half),
                                     np.where(periodic, half, 0.8 * half)))
        result = solve_safe(a, goal)
    else:
        reach = np.where(periodic, half, 1.6 * eta)
        goal = grid.cells_inside(Box(-reach, reach))
        solve = solve_reach if specification == "reach" else solve_reach_stay
        try:
            result = solve(a, goal)
        except Exception as error:  # an empty game is a legitimate outcome of a random case
            if "target" not in str(error):
                raise
            return None
    c = Controller.from_synthesis(a, result)
    if c.num_winning == 0 or (specification != "safe" and not np.any(c.value > 0)):
        return None
    return verify_controller(plant, a, c, samples=SAMPLES, disturbance=w,
                             rng=np.random.default_rng(rng.integers(2**31)))


CASES = {1: (8, 1), 2: (4, 2), 3: (2, 6), 4: (1, 24), 5: (1, 8)}
"""n -> (random systems, dimension orders per system): all orders for n <= 4."""


@pytest.mark.slow
@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_random_linear_systems_in_every_dimension_order_verify(n):
    rng = np.random.default_rng(100 + n)
    systems, orders_per_system = CASES[n]
    verified, runs = [], 0
    for _ in range(systems):
        periodic = tuple(bool(p) for p in rng.uniform(size=n) < 0.3) if n > 1 else (False,)
        if all(periodic):
            periodic = (False,) + periodic[1:]
        A, B = random_system(n, rng, periodic)
        counts = np.array([int(c) for c in rng.integers(*{1: (9, 15), 2: (7, 11), 3: (7, 10),
                                                          4: (7, 9), 5: (6, 8)}[n], size=n)])
        eta = np.where(periodic, 2.0 / counts, rng.uniform(0.15, 0.3, size=n))
        orders = list(itertools.permutations(range(n)))
        if len(orders) > orders_per_system:
            orders = [tuple(rng.permutation(n)) for _ in range(orders_per_system)]
        for order in orders:
            runs += 1
            Ap, Bp = permuted(A, B, order)
            w = None if runs % 2 else 0.02 * np.ones(n)
            spec = ("reach", "reach_stay", "safe")[runs % 3]
            result = _run_case(Ap, Bp, eta[list(order)], counts[list(order)],
                               [periodic[i] for i in order], w, rng, spec)
            if result is None:
                continue
            verified.append(spec)
            assert result.violations == 0, (order, spec, result.by_kind, result.examples[:2])
    assert len(verified) >= 0.6 * runs, (len(verified), runs)
    assert len(set(verified)) == 3 or n == 1


def _sparse_box_domain(grid, lower, upper):
    """Flat indices of the cells with multi-index in [lower, upper] (a small box in a huge grid)."""
    axes = [np.arange(lo, hi + 1) for lo, hi in zip(lower, upper, strict=True)]
    multi = np.stack([a.reshape(-1) for a in np.meshgrid(*axes, indexing="ij")], axis=1)
    return np.sort(grid.multi_to_flat(multi))


@pytest.mark.parametrize("counts, box_lower, box_size", [
    ([260, 256, 2], [0, 0, 0], [260, 256, 2]),  # dense, largest stride 66,560 > 2^16
    ([2**30, 3], [2**29, 0], [24, 3]),          # stride 2^30 > 2^31 / 4 cells per post
    ([2**16 + 7, 2**15 + 1, 5], [30_000, 16_000, 0], [12, 12, 5]),  # 1.1e10 cells
])
def test_grids_with_huge_strides_verify(counts, box_lower, box_size):
    n = len(counts)
    eta = np.full(n, 0.1)
    lower = np.asarray(box_lower)
    upper = lower + np.asarray(box_size) - 1
    grid = UniformGrid(np.zeros(n), eta, counts, (False,) * n)
    center = grid.origin + 0.5 * (lower + upper) * eta
    A = -0.8 * np.eye(n)
    A[0, 1] = 0.2
    B = np.eye(n)[:, :2]
    plant = linear_plant(A, B, center)
    domain = None if np.prod(box_size) == grid.num_cells else _sparse_box_domain(
        grid, lower, upper)
    options = PlantAbstractionOptions(AbstractionOptions(tau=0.2, substeps=5),
                                      disturbance_bound=0.01 * np.ones(n))
    a = abstract_plant(plant, grid, UniformGrid.from_box(plant.input_box, [1.0, 1.0]), options,
                       domain=domain)
    assert a.domain_cells.max() >= (2**31 if grid.num_cells > 2**31 else 0)
    assert int(grid.strides.max()) > 2**16
    goal = grid.multi_to_flat(np.clip(np.round((lower + upper) / 2).astype(int)[None, :]
                                      + np.array(list(itertools.product((-1, 0, 1), repeat=n))),
                                      lower, upper))
    target = np.zeros(a.num_cells, dtype=bool)
    target[a.local_index(goal)] = True
    c = Controller.from_synthesis(a, solve_reach(a, target))
    assert (c.value > 0).sum() > 10
    result = verify_controller(plant, a, c, samples=SAMPLES, disturbance=0.01 * np.ones(n),
                               rng=np.random.default_rng(1))
    assert result.violations == 0, (result.by_kind, result.examples[:2])


def _line_plant():
    return linear_plant(np.zeros((1, 1)), np.ones((1, 1)), name="line")


def test_a_wrong_model_is_caught_with_the_offending_cells():
    """A controller synthesized for x' = 2 u, run on x' = u, falls short: violations found."""
    fast, true = linear_plant(np.zeros((1, 1)), 2.0 * np.ones((1, 1))), _line_plant()
    grid = UniformGrid.from_box(Box([0.0], [4.0]), [0.1])
    inputs = UniformGrid.from_box(Box([-1.0], [1.0]), [1.0])
    a = abstract_plant(fast, grid, inputs, PlantAbstractionOptions(AbstractionOptions(tau=0.3)))
    target = grid.cells_inside(Box([1.75], [2.25]))
    c = Controller.from_synthesis(a, solve_reach(a, target))
    good = verify_controller(fast, a, c, samples=500)
    bad = verify_controller(true, a, c, samples=500)
    assert good.passed and good.summary().startswith("violations: 0 of 500")
    assert bad.violations > 0 and bad.offending_cells.size > 0
    assert bad.by_kind["value_not_lower"] + bad.by_kind["left_winning"] > 0
    assert bad.examples and bad.examples[0].kind in ("value_not_lower", "left_winning")


def test_between_samples_is_measured_and_guaranteed_with_the_option():
    """x' = u jumps five cells per step: over a one-cell obstacle unless inter_sample."""
    plant = _line_plant()
    grid = UniformGrid.from_box(Box([0.0], [4.0]), [0.1])
    inputs = UniformGrid.from_box(Box([-1.0], [1.0]), [1.0])
    avoid = grid.cells_meeting(Box([2.0], [2.0]))
    target = grid.cells_inside(Box([3.0], [4.0]))
    found = {}
    for inter in (False, True):
        options = PlantAbstractionOptions(AbstractionOptions(tau=0.5, inter_sample=inter))
        a = abstract_plant(plant, grid, inputs, options, avoid=avoid)
        c = Controller.from_synthesis(a, solve_reach(a, target, avoid=avoid))
        found[inter] = (c, verify_controller(plant, a, c, samples=400))
        forced = verify_controller(plant, a, c, samples=400,
                                   options=VerificationOptions(inter_sample=True))
        found[inter] += (forced,)
    plain, plain_result, plain_forced = found[False]
    assert plain.winning_index(np.array([[1.3]]))[0] >= 0  # the sampled guarantee jumps it
    assert plain_result.violations == 0 and plain_result.between_samples_violations > 0
    assert plain_forced.violations > 0
    assert plain_forced.by_kind["between_samples_in_avoid"] > 0
    guarded, guarded_result, guarded_forced = found[True]
    assert guarded.inter_sample and guarded.winning_index(np.array([[1.3]]))[0] < 0
    assert guarded_result.violations == 0 and guarded_result.between_samples_violations == 0
    assert guarded_result.inter_sample_checked and guarded_forced.violations == 0


def test_bad_arguments_are_named():
    plant = _line_plant()
    grid = UniformGrid.from_box(Box([0.0], [4.0]), [0.1])
    inputs = UniformGrid.from_box(Box([-1.0], [1.0]), [1.0])
    a = abstract_plant(plant, grid, inputs, PlantAbstractionOptions(AbstractionOptions(tau=0.2)))
    c = Controller.from_synthesis(a, solve_reach(a, grid.cells_inside(Box([1.75], [2.25]))))
    with pytest.raises(IdentityMismatchError, match="grid"):
        verify_controller(plant, UniformGrid.from_box(Box([0.0], [4.0]), [0.2]), c)
    with pytest.raises(DimensionError, match="disturbance"):
        verify_controller(plant, a, c, disturbance=[0.1, 0.1])
    with pytest.raises(Exception, match="samples"):
        verify_controller(plant, a, c, samples=0)
    with pytest.raises(Exception, match="corner_fraction"):
        VerificationOptions(corner_fraction=1.5)
    other = linear_plant(np.zeros((2, 2)), np.eye(2))
    with pytest.raises(DimensionError, match="n = 1"):
        verify_controller(other, a, c)
