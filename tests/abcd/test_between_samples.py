"""The reach set over [0, tau]: the boxes B_k cover finely integrated true trajectories."""

import numpy as np
import pytest

from systems.abcd.between_samples import hulls_and_displacements, interval_hull, pieces_pass
from systems.abcd.growth_bound import GrowthBound, growth_bound_operator
from systems.abcd.successor import rk4_flow, rk4_step, successor_displacements
from systems.box import Box
from systems.errors import ParameterError
from systems.plants import Pendulum, Unicycle
from systems.plants.plant import Plant

FINE_STEPS_PER_SUBSTEP = 40
"""True trajectories: RK4 with this many steps per abstraction substep (error ~1e-13)."""


def _oscillator_field(x, u):
    return [x[1], -100.0 * x[0] + u[0]]


def oscillator():
    """x'' = -100 x + u: a substep of 0.05 s turns the phase by 0.5 rad, so a coordinate peaks
    between two knots and only the margin m_k covers the peak."""

    return Plant("oscillator", _oscillator_field, ("x", "v"), ("u",), Box([-1.0], [1.0]),
                 growth_bound=lambda u, box: np.array([[0.0, 1.0], [100.0, 0.0]]))


def test_the_final_state_is_bit_identical_to_the_successor():
    plant = Pendulum()
    rng = np.random.default_rng(0)
    points = rng.uniform([2.5, -1.0], [3.5, 1.0], size=(50, 2))
    inputs = np.array([[-4.0], [0.0], [4.0]])
    radii = np.zeros((3, 10, 2))
    _, _, displacement = hulls_and_displacements(plant.f_batch, points, inputs, 0.01, 10, radii,
                                                 np.zeros(2), 7)
    np.testing.assert_array_equal(
        displacement, successor_displacements(plant.f_batch, points, inputs, 0.01, 10, 13))
    x = interval_hull(plant.f_batch, points, np.zeros((50, 1)), 0.01, 10, radii,
                      np.zeros(50, dtype=int), np.zeros(2))[2]
    np.testing.assert_array_equal(x, rk4_flow(plant.f_batch, points, np.zeros((50, 1)), 0.01, 10))


@pytest.mark.parametrize("plant, box, eta, u, w, tau, substeps", [
    (Pendulum(), Box([2.0, -2.0], [4.0, 2.0]), np.array([0.01, 0.05]), np.array([3.0]),
     np.array([0.05, 0.05]), 0.05, 5),
    (Unicycle(), Box([-1, -1, 0.0], [1, 1, 1.6]), np.array([0.05, 0.05, 0.1]),
     np.array([2.0, 1.5]), np.array([0.0, 0.03, 0.03]), 0.2, 4),
    (oscillator(), Box([-1.0, -10.0], [1.0, 10.0]), np.array([0.002, 0.02]), np.array([0.5]),
     np.array([0.0, 0.01]), 0.25, 5),
])
def test_the_boxes_cover_every_true_state_between_samples(plant, box, eta, u, w, tau, substeps):
    """From random points of a cell, under random piecewise-constant disturbances, every state
    of a fine integration lies in the box B_k of its substep."""
    growth = GrowthBound(matrix=plant.growth_bound_matrix, box=Box(box.lower - 1, box.upper + 1),
                         disturbance_bound=w)
    z = eta / 1e10
    radii = growth.interval_radii(0.5 * eta + z, u[None, :], tau, substeps)
    rng = np.random.default_rng(1)
    centers = rng.uniform(box.lower, box.upper, size=(20, plant.n))
    lows = np.empty((20, substeps, plant.n))
    highs = np.empty((20, substeps, plant.n))
    interval_hull(plant.f_batch, centers, np.tile(u, (20, 1)), tau, substeps, radii,
                  np.zeros(20, dtype=int), z, (lows, highs))
    h = tau / substeps / FINE_STEPS_PER_SUBSTEP
    for _ in range(20):  # draws of the starting point and the disturbance
        x = centers + rng.uniform(-0.5, 0.5, size=centers.shape) * eta
        for k in range(substeps):
            for step in range(FINE_STEPS_PER_SUBSTEP):
                if step % 10 == 0:
                    disturbance = rng.choice([-1.0, 1.0], size=x.shape) * w

                def field(X, U, d=disturbance):
                    return plant.f_batch(X, U) + d

                rk4_step(field, x, np.tile(u, (20, 1)), h)
                assert np.all(x >= lows[:, k] - 1e-12) and np.all(x <= highs[:, k] + 1e-12), k


def test_interval_radii_bound_the_growth_bound_inside_each_substep():
    """L with a negative diagonal: beta(t) first shrinks, so the knots alone would not bound it."""
    L = np.array([[-3.0, 0.5], [0.2, -0.1]])
    w = np.array([0.01, 0.0])
    growth = GrowthBound(matrix=lambda u, box: L, disturbance_bound=w)
    r = np.array([0.1, 0.01])
    tau, S = 0.5, 5
    bounds = growth.interval_radii(r, np.zeros((1, 1)), tau, S)[0]
    for k in range(S):
        for t in np.linspace(k * tau / S, (k + 1) * tau / S, 21):
            E, drift = growth_bound_operator(L, t, w) if t > 0 else (np.eye(2), np.zeros(2))
            assert np.all(E @ r + drift <= bounds[k] + 1e-15), (k, t)
    beta = [growth_bound_operator(L, t, w) for t in (0.01, 0.1)]
    assert (beta[1][0] @ r)[0] < (beta[0][0] @ r)[0] < r[0]  # not monotone: shrinking


def test_interval_radii_need_a_metzler_matrix_form():
    with pytest.raises(ParameterError, match="not Metzler"):
        GrowthBound(matrix=lambda u, box: np.array([[0.0, -1.0], [0.0, 0.0]])).interval_radii(
            np.ones(2), np.zeros((1, 1)), 0.1, 2)
    with pytest.raises(ParameterError, match="matrix form"):
        GrowthBound(radius_post=lambda r, u: r).interval_radii(np.ones(2), np.zeros((1, 1)),
                                                                0.1, 2)


def test_pieces_pass_rejects_a_box_the_hull_hides():
    """A curve that goes around a corner: the hull meets the corner, the boxes do not."""
    def turn(X, U):
        out = np.zeros_like(X)
        out[:, 0] = np.where(X[:, 1] < 1.0, 0.0, 1.0)
        out[:, 1] = np.where(X[:, 1] < 1.0, 1.0, 0.0)
        return out

    radii = np.full((1, 20, 2), 0.01)
    low, high, _ = interval_hull(turn, np.zeros((1, 2)), np.zeros((1, 1)), 2.0, 20, radii,
                                 np.zeros(1, dtype=int), np.zeros(2))
    assert low[0, 0] < 0.5 < high[0, 0] and low[0, 1] < 0.5 < high[0, 1]

    def misses_corner(lower, upper):  # the obstacle [0.4, 0.6] x [0.4, 0.6] off the L-shape
        return ~np.all((lower <= 0.6) & (upper >= 0.4), axis=1)

    assert not misses_corner(low, high)[0]
    assert pieces_pass(turn, np.zeros((1, 2)), np.zeros((1, 1)), 2.0, 20, radii,
                       np.zeros(1, dtype=int), np.zeros(2), misses_corner)[0]
