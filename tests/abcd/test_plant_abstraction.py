"""abstract_plant: the plant's growth bound, hand-written or derived, and the check between them."""

import logging

import numpy as np

from systems.abcd import AbstractionOptions, PlantAbstractionOptions, UniformGrid, abstract_plant
from systems.abcd.plant_abstraction import default_growth_box
from systems.box import Box
from systems.plants import Plant


def _oscillator(growth_bound=None) -> Plant:
    """x1' = x2, x2' = -4 sin(x1) + u: |D_1 f_2| <= 4 everywhere."""
    return Plant("oscillator", lambda x, u: [x[1], -4.0 * np.sin(x[0]) + u[0]], ("q", "v"),
                 ("u",), Box([-1.0], [1.0]), state_box=Box([-1.0, -1.0], [1.0, 1.0]),
                 growth_bound=growth_bound)


def _abstract(plant: Plant):
    grid = UniformGrid.from_box(Box([-0.5, -0.5], [0.5, 0.5]), [0.05, 0.05])
    inputs = UniformGrid.from_box(plant.input_box, [1.0])
    return abstract_plant(plant, grid, inputs,
                          PlantAbstractionOptions(AbstractionOptions(tau=0.05)))


def test_a_too_small_hand_bound_is_reported(caplog):
    too_small = _oscillator(lambda u, box: np.array([[0.0, 1.0], [0.5, 0.0]]))
    with caplog.at_level(logging.WARNING):
        _abstract(too_small)
    assert any("smaller" in r.getMessage() for r in caplog.records), caplog.text


def test_a_sound_hand_bound_is_not_reported_and_matches_the_derived_one(caplog):
    hand = _oscillator(lambda u, box: np.array([[0.0, 1.0], [4.0, 0.0]]))
    with caplog.at_level(logging.WARNING):
        with_hand = _abstract(hand)
    assert not any("smaller" in r.getMessage() for r in caplog.records), caplog.text
    derived = _abstract(_oscillator())
    assert derived.num_transitions <= with_hand.num_transitions
    np.testing.assert_array_less(derived.radii, with_hand.radii + 1e-12)


def test_default_growth_box_of_a_sparse_mask_equals_that_of_its_flat_indices():
    """A domain given as a mask whose cells all lie in the last chunk (once: zero-size max)."""

    plant = _oscillator()
    grid = UniformGrid.from_box(Box([-1.0, -1.0], [1.0, 1.0]), [0.001, 0.001])
    mask = np.zeros(grid.num_cells, dtype=bool)
    mask[-10:] = True
    inputs = UniformGrid.from_box(plant.input_box, [1.0]).centers()
    from_mask = default_growth_box(plant, grid, inputs, 0.05, mask)
    from_flat = default_growth_box(plant, grid, inputs, 0.05, np.flatnonzero(mask))
    assert from_mask == from_flat
