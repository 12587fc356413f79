"""The comparison's common norm: radii of ellipses and of winning sets against brute force."""

import itertools

import numpy as np

from studies.compare.certificates import ellipse_radius, winning_box_radius
from systems.abcd import Controller, UniformGrid
from systems.box import Box


def test_ellipse_radius_is_the_largest_scaled_box_inside():
    rng = np.random.default_rng(4)
    A = rng.standard_normal((3, 3))
    S, rho, delta = A @ A.T + np.eye(3), 2.5, np.array([0.1, 0.4, 2.0])
    r = ellipse_radius(S, rho, delta)
    corners = np.array(list(itertools.product((-1.0, 1.0), repeat=3))) * delta
    values = np.einsum("ki,ij,kj->k", corners, S, corners)
    assert np.isclose(np.max(values) * r**2, rho)
    inside = r * corners * (1 - 1e-9)
    assert np.all(np.einsum("ki,ij,kj->k", inside, S, inside) <= rho)
    outside = r * corners * (1 + 1e-6)  # a slightly larger box leaves the ellipse
    assert np.any(np.einsum("ki,ij,kj->k", outside, S, outside) > rho)
    assert ellipse_radius(S, 0.0, delta) == 0.0


class _Winning:
    """A stand-in with Controller's grid, cells and winning_index."""

    winning_index = Controller.winning_index

    def __init__(self, grid, cells):
        self.grid, self.cells = grid, np.sort(cells)


def test_winning_box_radius_matches_a_dense_search():
    grid = UniformGrid.from_box(Box([0.0, 0.0], [2.0, 1.0]), [0.1, 0.05])
    centres = grid.centers()
    rng = np.random.default_rng(5)
    losing = rng.random(grid.num_cells) < 0.02
    losing |= np.abs(centres[:, 0] - 1.37) < 0.06  # a losing column
    cells = np.flatnonzero(~losing)
    controller = _Winning(grid, cells)
    center, delta = np.array([1.02, 0.51]), np.array([0.5, 0.1])
    if controller.winning_index(center[None, :])[0] < 0:
        controller = _Winning(grid, np.union1d(cells, grid.point_to_flat(center[None, :])))
    r = winning_box_radius(controller, center, delta)
    assert r > 0
    # Every point of the box of radius r wins; some point of a slightly larger box loses.
    u = rng.uniform(-1.0, 1.0, (200_000, 2))
    assert np.all(controller.winning_index(center + r * (1 - 1e-9) * u * delta) >= 0)
    assert np.any(controller.winning_index(center + r * 1.05 * u * delta) < 0)
