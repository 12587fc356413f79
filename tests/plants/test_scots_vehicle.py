"""SCOTS v0.2's vehicle: its vector field, its growth bound, and SCOTS's transition count."""

import numpy as np

from systems.abcd import AbstractionOptions, PlantAbstractionOptions, UniformGrid, abstract_plant
from systems.abcd.growth_bound import growth_bound_operator
from systems.plants.scots_vehicle import (
    SCOTS_VEHICLE_OBSTACLES,
    SCOTS_VEHICLE_TARGET,
    ScotsVehicle,
    scots_obstacle_cells,
)

SCOTS_TRANSITIONS = 35_772_302
"""Our count with SCOTS's conventions; SCOTS v0.2 reports 35.8 M for this example."""


def test_vector_field_is_scots_rhs():
    plant = ScotsVehicle()
    x, u = np.array([1.0, 2.0, 0.3]), np.array([0.6, -0.3])
    alpha = np.arctan(np.tan(u[1]) / 2.0)
    expected = [u[0] * np.cos(alpha + x[2]) / np.cos(alpha),
                u[0] * np.sin(alpha + x[2]) / np.cos(alpha), u[0] * np.tan(u[1])]
    np.testing.assert_allclose(plant.f(x, u), expected, rtol=1e-15)


def test_growth_bound_is_scots_radius_post_and_bounds_the_jacobian():
    plant = ScotsVehicle()
    rng = np.random.default_rng(2)
    for u in rng.uniform(-1, 1, size=(10, 2)):
        L = plant.growth_bound_matrix(u)
        E, _ = growth_bound_operator(L, 0.3, np.zeros(3))
        r = np.array([0.1, 0.1, 0.1])
        c = abs(u[0]) * np.sqrt(np.tan(u[1]) ** 2 / 4 + 1)
        np.testing.assert_allclose(E @ r, [r[0] + c * r[2] * 0.3, r[1] + c * r[2] * 0.3, r[2]],
                                   rtol=1e-14)
        for x in rng.uniform([0, 0, -3.5], [10, 10, 3.5], size=(20, 3)):
            A, _ = plant.jacobians(x, u)
            off = np.abs(A) - np.diag(np.diag(np.abs(A)))
            assert np.all(off <= L + 1e-12) and np.all(np.diag(A) <= np.diag(L) + 1e-12)


def test_scots_vehicle_abstraction_has_scots_counts():
    plant = ScotsVehicle()
    grid = UniformGrid.from_box(plant.state_box, [0.2, 0.2, 0.2])
    inputs = UniformGrid.from_box(plant.input_box, [0.3, 0.3])
    a = abstract_plant(plant, grid, inputs, PlantAbstractionOptions(AbstractionOptions(tau=0.3)),
                       avoid=scots_obstacle_cells(grid))
    assert (a.num_cells, a.num_inputs) == (91035, 49)
    assert a.num_transitions == SCOTS_TRANSITIONS


VEHICLE_CC_OBSTACLES = [
    (1, 1.2, 0, 9), (2.2, 2.4, 0, 5), (2.2, 2.4, 6, 10), (3.4, 3.6, 0, 9), (4.6, 4.8, 1, 10),
    (5.8, 6, 0, 6), (5.8, 6, 7, 10), (7, 7.2, 1, 10), (8.2, 8.4, 0, 8.5), (8.4, 9.3, 8.3, 8.5),
    (9.3, 10, 7.1, 7.3), (8.4, 9.3, 5.9, 6.1), (9.3, 10, 4.7, 4.9), (8.4, 9.3, 3.5, 3.7),
    (9.3, 10, 2.3, 2.5),
]
"""``H[15][4]`` of SCOTS v0.2's examples/vehicle/vehicle.cc, rows (x_lo, x_hi, y_lo, y_hi)."""


def test_obstacles_are_vehicle_cc_s():
    np.testing.assert_array_equal(SCOTS_VEHICLE_OBSTACLES, np.array(VEHICLE_CC_OBSTACLES))


def test_target_is_vehicle_cc_s():
    """vehicle.cc: 9 <= x - eta/2, x + eta/2 <= 9.5, 0 <= y - eta/2, y + eta/2 <= 0.5."""
    plant = ScotsVehicle()
    grid = UniformGrid.from_box(plant.state_box, [0.2, 0.2, 0.2])
    c = grid.centers()
    h = grid.eta / 2
    expected = ((9 <= c[:, 0] - h[0]) & (c[:, 0] + h[0] <= 9.5) & (0 <= c[:, 1] - h[1])
                & (c[:, 1] + h[1] <= 0.5))
    np.testing.assert_array_equal(grid.cells_inside(SCOTS_VEHICLE_TARGET), expected)
    assert expected.sum() == 4 * 35  # x in {9.2, 9.4}... 2 x 2 positions x 35 headings


def test_obstacle_cells_follow_vehicle_cc_s_inflation():
    """A cell is an obstacle cell when its centre lies within an obstacle inflated by eta / 2."""
    plant = ScotsVehicle()
    grid = UniformGrid.from_box(plant.state_box, [0.2, 0.2, 0.2])
    mask = scots_obstacle_cells(grid)
    c = grid.centers()
    e = 0.1 + 1e-10
    expected = np.zeros(grid.num_cells, dtype=bool)
    for x_lo, x_hi, y_lo, y_hi in VEHICLE_CC_OBSTACLES:
        expected |= ((x_lo - e <= c[:, 0]) & (c[:, 0] <= x_hi + e) & (y_lo - e <= c[:, 1])
                     & (c[:, 1] <= y_hi + e))
    np.testing.assert_array_equal(mask, expected)
    corridor = np.array([[9.6, 1.6, 0.0], [9.6, 2.4, 0.0]])  # the old obstacle 15 and the true one
    flat = grid.point_to_flat(corridor)
    assert mask[flat].tolist() == [False, True]
