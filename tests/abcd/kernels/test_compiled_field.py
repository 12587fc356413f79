"""The compiled generic kernel: the numpy path's transitions pair for pair, the invariance
shortcut's on SCOTS's vehicle, ties recomputed, errors named."""

import pickle
from dataclasses import replace

import numpy as np
import pytest

from systems.abcd import (
    AbstractionOptions,
    GrowthBound,
    PlantAbstractionOptions,
    UniformGrid,
    abstract_plant,
    compute_abstraction,
)
from systems.abcd import catalog as abcd_cases
from systems.abcd.catalog import unicycle_reference
from systems.abcd.kernels.compiled_field import TIE_CELLS, CompiledField, run_posts
from systems.abcd.kernels.kernel_source import input_terms_source, vector_field_source
from systems.abcd.successor import rk4_flow
from systems.abcd.tube import TubeOptions, build_tube
from systems.box import Box
from systems.errors import ParameterError
from systems.plants import Pendulum, Plant, Unicycle
from systems.plants.scots_vehicle import ScotsVehicle, scots_obstacle_cells
from tests.plants.test_scots_vehicle import SCOTS_TRANSITIONS

FIELDS = ("domain_cells", "avoid_cells", "post_offset", "post_extent", "radii", "offset_min",
          "offset_max")

SMALLEST_ETA = 0.01
"""The finest cell width of the cases below."""


def _line_plant():
    return Plant("line", lambda x, u: [u[0]], ("x",), ("u",), Box([-1.0], [1.0]),
                 growth_bound=lambda u, box: np.zeros((1, 1)))


def _kernels(plant, grid, input_grid, options, domain=None, avoid=None):
    """The same abstraction by the compiled kernel and by numpy."""
    out = []
    for kernel in ("compiled", "numpy"):
        o = replace(options, abstraction=replace(options.abstraction, kernel=kernel))
        out.append(abstract_plant(plant, grid, input_grid, o, domain=domain, avoid=avoid))
    return out


def assert_same_abstraction(a, b):
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.num_transitions == b.num_transitions


@pytest.mark.slow
def test_the_vehicles_generic_compiled_path_is_the_invariance_shortcut_with_scots_count():
    plant = ScotsVehicle()
    grid = UniformGrid.from_box(plant.state_box, [0.2, 0.2, 0.2])
    inputs = UniformGrid.from_box(plant.input_box, [0.3, 0.3])
    avoid = scots_obstacle_cells(grid)
    results = [abstract_plant(plant, grid, inputs, PlantAbstractionOptions(AbstractionOptions(
        tau=0.3, use_translation_invariance=shortcut, kernel="compiled")), avoid=avoid)
        for shortcut in (False, True)]
    assert_same_abstraction(*results)
    assert results[0].num_transitions == SCOTS_TRANSITIONS


@pytest.mark.slow
def test_the_vehicle_compiled_equals_numpy_on_part_of_its_workspace():
    plant = ScotsVehicle()
    grid = UniformGrid.from_box(Box([0.0, 0.0, -3.5], [4.0, 4.0, 3.5]), [0.2, 0.2, 0.2])
    inputs = UniformGrid.from_box(plant.input_box, [0.3, 0.3])
    options = PlantAbstractionOptions(AbstractionOptions(tau=0.3,
                                                         use_translation_invariance=False))
    compiled, numpy_path = _kernels(plant, grid, inputs, options, avoid=scots_obstacle_cells(grid))
    assert_same_abstraction(compiled, numpy_path)
    assert compiled.num_transitions > 0


@pytest.mark.slow
@pytest.mark.parametrize("disturbed", [False, True])
def test_the_paper_pendulum_tube_compiled_equals_numpy(disturbed):
    from systems.trajopt.catalog import paper_reference

    reference = paper_reference("pendulum_swing_up")
    tube = build_tube(reference, TubeOptions(eta=[0.004, 0.02], radius_cells=[6, 6],
                                             node_spacing=0.02, t_start=reference.t_f - 0.3,
                                             t_end=reference.t_f))
    plant = Pendulum(input_limit=4.0)
    options = PlantAbstractionOptions(AbstractionOptions(tau=0.01, substeps=10),
                                      disturbance_bound=[0.01, 0.01] if disturbed else None)
    compiled, numpy_path = _kernels(plant, tube.grid, UniformGrid.from_box(plant.input_box, [1.0]),
                                    options, domain=tube.domain)
    assert_same_abstraction(compiled, numpy_path)
    assert compiled.valid_pairs.any() and not compiled.valid_pairs.all()


@pytest.mark.slow
def test_the_paper_unicycle_tube_compiled_equals_numpy_without_the_shortcut():
    tube = build_tube(unicycle_reference(1.0, 1.03),
                      TubeOptions(eta=[0.025, 0.025, 0.03], radius_cells=[5, 5, 5],
                                  node_spacing=0.1))
    plant = Unicycle(input_limit=2.4)
    options = PlantAbstractionOptions(
        AbstractionOptions(tau=0.1, substeps=10, use_translation_invariance=False),
        disturbance_bound=[0.0, 0.025, 0.025])
    compiled, numpy_path = _kernels(plant, tube.grid,
                                    UniformGrid.from_box(plant.input_box, [0.6, 0.6]), options,
                                    domain=tube.domain)
    assert_same_abstraction(compiled, numpy_path)


@pytest.mark.parametrize("tau", [0.1, 0.15, 0.2])
def test_ties_are_flagged_and_recomputed_by_numpy(tau):
    """With z = 0 the post edges of x' = u fall exactly on cell boundaries: every pair ties."""
    plant = _line_plant()
    grid = UniformGrid.from_box(Box([0.0], [1.0]), [0.1])
    inputs = UniformGrid.from_box(plant.input_box, [0.5])
    options = PlantAbstractionOptions(AbstractionOptions(tau=tau, measurement_error=np.zeros(1)))
    compiled, numpy_path = _kernels(plant, grid, inputs, options)
    assert_same_abstraction(compiled, numpy_path)
    field = CompiledField(plant)
    ties = run_posts(field, grid, grid.flat_to_multi(np.arange(grid.num_cells)),
                     np.zeros(grid.num_cells, dtype=bool), inputs.centers(),
                     compiled.radii, tau, 10)
    assert ties.size > 0


@pytest.mark.parametrize("make, box", [
    (ScotsVehicle, Box([0.0, 0.0, -3.5], [10.0, 10.0, 3.5])),
    (lambda: Pendulum(input_limit=4.0), Box([-3.0, -3.0], [3.0, 3.0])),
    (Unicycle, Box([-1.0, -1.0, -3.0], [1.0, 1.0, 3.0])),
    (abcd_cases.double_integrator_drag, Box([0, 0, -1, -1], [10, 10, 1, 1])),
    (abcd_cases.kinematic_car, Box([0, 0, -0.6, 0, -0.3], [12, 4, 0.6, 0.6, 0.3])),
    (abcd_cases.cartpole_4d_plant, Box([-1.0, 2.8, -2.0, -1.0], [1.0, 3.5, 2.0, 1.0])),
])
def test_the_kernels_successor_is_numpys(make, box):
    plant = make()
    field = CompiledField(plant)
    rng = np.random.default_rng(3)
    points = rng.uniform(box.lower, box.upper, size=(2000, plant.n))
    lo, hi = np.maximum(plant.input_box.lower, -5.0), np.minimum(plant.input_box.upper, 5.0)
    inputs = rng.uniform(lo, hi, size=(7, plant.m))
    which = rng.integers(0, 7, size=2000)
    ours = field.successors(points, which, inputs, 0.3, 5)
    theirs = rk4_flow(plant.f_batch, points, inputs[which], 0.3, 5)
    # Measured: 0 for the paper's plants and SCOTS's vehicle, <= 4.4e-16 (cart-pole): ulps.
    assert np.max(np.abs(ours - theirs)) / SMALLEST_ETA < TIE_CELLS / 100


def test_input_only_subexpressions_are_hoisted():
    text, count = input_terms_source(ScotsVehicle())
    assert count == 3 and "np.tan(u[1])" in text
    assert "tan" not in vector_field_source(ScotsVehicle())  # read from q[k] in the RK4 loop
    assert input_terms_source(Unicycle())[1] == 0


def test_a_compiled_field_pickles_as_its_plant():
    field = CompiledField(ScotsVehicle())
    again = pickle.loads(pickle.dumps(field))
    assert again.key == field.key and again.source == field.source
    X = np.random.default_rng(0).normal(size=(5, 3))
    np.testing.assert_array_equal(again(X, np.ones((5, 2))), field.plant.f_batch(X, np.ones(2)))


def test_kernel_choices_are_checked():
    grid = UniformGrid.from_box(Box([0.0], [1.0]), [0.1])
    growth = GrowthBound(matrix=lambda u, box: np.zeros((1, 1)))
    with pytest.raises(ParameterError, match="kernel='compiled'\\) needs the vector field"):
        compute_abstraction(lambda X, U: U, grid, np.array([[1.0]]), growth,
                            AbstractionOptions(tau=0.1, kernel="compiled"))
    field = CompiledField(_line_plant())
    with pytest.raises(ParameterError, match="does not check between samples"):
        compute_abstraction(field, grid, np.array([[1.0]]), growth,
                            AbstractionOptions(tau=0.1, kernel="compiled", inter_sample=True))
    with pytest.raises(ParameterError, match="kernel must be one of"):
        AbstractionOptions(tau=0.1, kernel="fast")
    # auto with inter_sample runs numpy, and agrees with an explicit numpy run
    runs = [compute_abstraction(field, grid, np.array([[1.0]]), growth,
                                AbstractionOptions(tau=0.1, kernel=e, inter_sample=True))
            for e in ("auto", "numpy")]
    assert_same_abstraction(*runs)


def test_posts_too_far_from_their_source_are_refused():
    plant = Plant("fast_line", lambda x, u: [1e5 * u[0]], ("x",), ("u",), Box([-1.0], [1.0]),
                  growth_bound=lambda u, box: np.zeros((1, 1)))
    grid = UniformGrid.from_box(Box([-1e5], [1e5]), [1.0])
    with pytest.raises(ParameterError, match="32767 cells"):
        abstract_plant(plant, grid, UniformGrid.from_box(plant.input_box, [1.0]),
                       PlantAbstractionOptions(AbstractionOptions(tau=1.0, kernel="compiled"),
                                               growth_box=Box([-1e6], [1e6])))
