"""The 5-D car's lane case: inputs that keep integrator posts off cell boundaries, a growth box
that holds every path whose end stays in the domain, the grids and the lane cells."""

import numpy as np
import pytest

from systems.abcd import AbstractionOptions, PlantAbstractionOptions, UniformGrid, abstract_plant
from systems.abcd.car_lane import (
    COARSE_ETA,
    LANE_DISTURBANCE,
    LANE_STATE_BOX,
    LANE_TAU,
    REFINEMENT,
    car_lane_case,
    coarse_grid_over,
    lane_growth_box,
    lane_inputs,
)
from systems.box import Box
from systems.plants.kinematic_car import kinematic_car

FINE_ETA = COARSE_ETA / REFINEMENT


def test_every_input_moves_speed_and_steering_by_an_odd_number_of_half_cells():
    inputs = lane_inputs().centers()
    for j, dim in ((0, 3), (1, 4)):
        halves = inputs[:, j] * LANE_TAU / (0.5 * FINE_ETA[dim])
        np.testing.assert_allclose(halves, np.round(halves), atol=1e-9)
        assert np.all(np.round(halves).astype(int) % 2 == 1)
    assert inputs.shape == (16, 2)


@pytest.mark.slow
def test_a_whole_cell_shift_meets_three_cells_and_a_half_cell_shift_two():
    # the cause the lane inputs remove, on a small (v, delta) grid of the car
    plant = kinematic_car()
    grid = UniformGrid.from_box(Box([0.0, 0.5, -0.1, 0.4, -0.1], [3.0, 1.5, 0.1, 0.6, 0.1]),
                                [0.3, 0.1, 0.025, 0.1, 0.025])
    inputs = UniformGrid(np.array([0.0, 0.0]), np.array([1.0, 0.5 * 0.025 / LANE_TAU]),
                         np.array([1, 2]), (False, False))
    options = PlantAbstractionOptions(AbstractionOptions(tau=LANE_TAU, substeps=6,
                                                         use_translation_invariance=False))
    abstraction = abstract_plant(plant, grid, inputs, options)
    middle = int(np.searchsorted(abstraction.domain_cells,
                                 grid.point_to_flat(np.array([[1.2, 1.0, 0.0, 0.5, 0.0]]))[0]))
    _, whole = abstraction.post_box(np.array([middle]), 0)  # omega = 0: edges on boundaries
    _, half = abstraction.post_box(np.array([middle]), 1)   # half a cell
    assert whole[0, 4] == 3 and half[0, 4] == 2


def test_paths_that_end_in_the_domain_stay_in_the_growth_box():
    plant = kinematic_car()
    covered = coarse_grid_over(LANE_STATE_BOX, FINE_ETA, REFINEMENT).covered_box
    box = lane_growth_box(covered, LANE_TAU, LANE_DISTURBANCE)
    rng = np.random.default_rng(3)
    lower, upper = covered.lower, covered.upper
    x = rng.uniform(lower, upper, size=(4000, 5))
    u = lane_inputs().centers()[rng.integers(0, 16, size=4000)]
    w = rng.uniform(-1, 1, size=(4000, 5)) * LANE_DISTURBANCE
    inside_path = np.ones(4000, dtype=bool)
    h = LANE_TAU / 200
    for _ in range(200):  # explicit Euler, fine: only the box membership is checked
        x = x + h * (plant.f_batch(x, u) + w)
        inside_path &= box.contains(x)
    ends_inside = np.all((x >= lower) & (x <= upper), axis=1)
    assert ends_inside.sum() > 500
    assert inside_path[ends_inside].all()


def test_the_coarse_grid_refines_to_cells_centred_on_the_box_corners():
    coarse = coarse_grid_over(LANE_STATE_BOX, FINE_ETA, REFINEMENT)
    fine = car_lane_case(False).problem.fine_grid
    np.testing.assert_allclose(fine.origin, LANE_STATE_BOX.lower)
    np.testing.assert_allclose(fine.eta, FINE_ETA)
    assert np.all(fine.last >= LANE_STATE_BOX.upper - 1e-9)  # padded to whole coarse cells
    assert np.all(coarse.counts * REFINEMENT == fine.counts)


def test_the_lane_is_the_box_and_the_quick_case_is_smaller():
    case = car_lane_case(True)
    fine = case.problem.fine_grid
    lane = case.problem.cells("region", fine)
    y = fine.centers(np.flatnonzero(lane))[:, 1]
    assert np.all((y >= LANE_STATE_BOX.lower[1] - 1e-9) & (y <= LANE_STATE_BOX.upper[1] + 1e-9))
    assert lane.sum() < fine.num_cells  # the padded top row is left out
    full = car_lane_case(False)
    assert full.problem.coarse_grid.num_cells > case.problem.coarse_grid.num_cells
    assert full.initial_state[0] < case.initial_state[0]
