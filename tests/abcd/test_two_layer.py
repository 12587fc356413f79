"""Two-layer synthesis on a 4-D double integrator with drag (not in the paper), checked against
the single fine-grid synthesis of the same problem and by ``verify_controller``."""

import numpy as np
import pytest

from systems.abcd import (
    AbstractionOptions,
    PlantAbstractionOptions,
    UniformGrid,
    abstract_plant,
    solve_reach,
    verify_controller,
)
from systems.abcd.two_layer import (
    TwoLayerProblem,
    dilate_cells,
    fine_mask,
    refine_grid,
    solve_two_layer,
)
from systems.box import Box
from systems.errors import DimensionError, ParameterError, ParameterTypeError
from systems.plants.double_integrator_drag import double_integrator_drag

TARGET = Box([3.0, 3.0, -0.6, -0.6], [4.0, 4.0, 0.6, 0.6])
OBSTACLE = Box([1.5, 0.0], [2.5, 2.0])


def _avoid(grid):
    centers, half = grid.centers()[:, :2], 0.5 * grid.eta[:2]
    return np.all((centers + half >= OBSTACLE.lower) & (centers - half <= OBSTACLE.upper), axis=1)


def _problem(band=1, region=None):
    plant = double_integrator_drag()
    coarse = UniformGrid.from_box(Box([0, 0, -1, -1], [4, 4, 1, 1]), [0.4, 0.4, 0.25, 0.25])
    options = PlantAbstractionOptions(AbstractionOptions(tau=0.5, substeps=4,
                                                         use_translation_invariance=False))
    return TwoLayerProblem(plant, coarse, [2, 2, 1, 1],
                           UniformGrid.from_box(plant.input_box, [1.0, 1.0]), options,
                           lambda g: g.cells_inside(TARGET), avoid=_avoid, region=region,
                           band=band)


@pytest.fixture(scope="module")
def solved():
    problem = _problem()
    two = solve_two_layer(problem)
    fine = problem.fine_grid
    abstraction = abstract_plant(problem.plant, fine, problem.input_grid, problem.options,
                                 avoid=_avoid(fine))
    single = solve_reach(abstraction, fine.cells_inside(TARGET), avoid=_avoid(fine))
    return problem, two, abstraction.domain_cells[single.winning]


def test_refined_cells_tile_their_coarse_cell():
    coarse = UniformGrid.from_box(Box([0.0, -1.0], [2.0, 1.0]), [0.5, 0.4])
    fine = refine_grid(coarse, [2, 4])
    assert np.allclose(fine.eta, [0.25, 0.1])
    np.testing.assert_allclose(fine.covered_box.lower, coarse.covered_box.lower)
    np.testing.assert_allclose(fine.covered_box.upper, coarse.covered_box.upper)
    mask = np.zeros(coarse.num_cells, dtype=bool)
    mask[7] = True
    inside = fine.centers(np.flatnonzero(fine_mask(coarse, mask, [2, 4])))
    assert inside.shape[0] == 8  # 2 x 4 fine cells, centred on the coarse cell's centre
    np.testing.assert_allclose(inside.mean(axis=0), coarse.centers(np.array([7]))[0])
    assert np.all(coarse.point_to_flat(inside) == 7)


def test_dilation_is_the_linf_neighbourhood():
    grid = UniformGrid.from_box(Box([0.0, 0.0], [6.0, 6.0]), [1.0, 1.0])
    mask = np.zeros(grid.num_cells, dtype=bool)
    mask[grid.point_to_flat(np.array([[3.0, 3.0]]))] = True
    near = grid.centers(np.flatnonzero(dilate_cells(grid, mask, 2)))
    assert near.shape[0] == 25 and np.all(np.abs(near - 3.0).max(axis=1) <= 2.0)


@pytest.mark.slow
def test_two_layer_never_claims_a_cell_the_fine_synthesis_loses(solved):
    problem, two, fine_winning = solved
    claimed = two.controller.cells
    assert np.isin(claimed, fine_winning).all()
    coarse_won = two.coarse_abstraction.domain_cells[two.coarse_result.winning]
    from_coarse = np.flatnonzero(fine_mask(problem.coarse_grid, np.isin(
        np.arange(problem.coarse_grid.num_cells), coarse_won), problem.refinement))
    # every fine cell of the coarse winning set is claimed, and the fine layer adds more
    assert np.isin(from_coarse, claimed).all()
    assert claimed.size > from_coarse.size and coarse_won.size > 0
    assert two.fine_abstraction.num_cells < problem.fine_grid.num_cells


@pytest.mark.slow
def test_the_combined_controller_is_sound_by_fine_simulation(solved):
    problem, two, _ = solved
    result = verify_controller(problem.plant, two.fine_abstraction, two.controller, samples=400,
                               rng=np.random.default_rng(5))
    assert result.checked == 400 and result.violations == 0, result.summary()


def test_bad_problems_are_refused():
    with pytest.raises(DimensionError, match="refinement"):
        refine_grid(UniformGrid.from_box(Box([0.0], [1.0]), [0.5]), [2, 2])
    with pytest.raises(ParameterError, match="refinement"):
        refine_grid(UniformGrid.from_box(Box([0.0], [1.0]), [0.5]), [0])
    with pytest.raises(ParameterTypeError, match="target"):
        TwoLayerProblem(**{**_problem().__dict__, "target": TARGET})
    with pytest.raises(DimensionError, match="region"):
        solve_two_layer(_problem(region=lambda g: np.ones(3, dtype=bool)))
