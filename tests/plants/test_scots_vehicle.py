"""SCOTS v0.2's vehicle: its vector field, its growth bound, and SCOTS's transition count."""

import numpy as np

from systems.abcd import AbstractionOptions, PlantAbstractionOptions, UniformGrid, abstract_plant
from systems.abcd.growth_bound import growth_bound_operator
from systems.plants.scots_vehicle import ScotsVehicle, scots_obstacle_cells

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
