"""The abstraction of a numeric-route plant: refused without a sound growth bound, and with
one the same transition relation as the symbolic route of the same model."""

import numpy as np
import pytest

from systems.abcd import AbstractionOptions, PlantAbstractionOptions, UniformGrid, abstract_plant
from systems.box import Box
from systems.errors import GrowthBoundError
from systems.plants import Plant
from systems.plants.models import model_path

STATES = Box([2.8, -0.5], [3.4, 0.5])  # around the upright of pendulum.urdf


def _abstract(plant: Plant):
    grid = UniformGrid.from_box(STATES, [0.05, 0.1])
    inputs = UniformGrid.from_box(plant.input_box, [1.5])
    return abstract_plant(plant, grid, inputs,
                          PlantAbstractionOptions(AbstractionOptions(tau=0.05, kernel="numpy")))


def test_a_numeric_plant_without_a_growth_bound_is_refused_naming_the_fix():
    plant = Plant.from_multibody(model_path("pendulum.urdf"), route="numeric", state_box=STATES)
    with pytest.raises(GrowthBoundError, match="growth_bound=L"):
        _abstract(plant)


def test_with_the_symbolic_routes_bound_it_gives_the_symbolic_routes_relation():
    path = model_path("pendulum.urdf")
    symbolic = Plant.from_multibody(path, route="symbolic", state_box=STATES)
    numeric = Plant.from_multibody(path, route="numeric", state_box=STATES,
                                   growth_bound=symbolic.derived_growth_bound_matrix)
    ours, theirs = _abstract(numeric), _abstract(symbolic)
    assert ours.num_transitions == theirs.num_transitions > 0
    np.testing.assert_array_equal(ours.post_offset, theirs.post_offset)
    np.testing.assert_array_equal(ours.post_extent, theirs.post_extent)
