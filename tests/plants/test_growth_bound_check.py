"""Checking a hand-written growth bound against the derived one."""

import logging

import numpy as np

from systems.box import Box
from systems.plants import Pendulum, Plant
from systems.plants.growth_bound_check import check_growth_bound


def _pendulum_field(x, u):
    return [x[1], -19.6 * np.sin(x[0]) - 0.4 * x[1] + 4.0 * u[0]]


def _too_small(u, box):
    """Forgets the gravity coupling |D_1 f_2| = 19.6 |cos x_1|: unsound."""
    return np.array([[0.0, 1.0], [1.0, -0.4]])


def test_the_papers_hand_bound_agrees_with_the_derived_one(caplog):
    plant = Pendulum()
    with caplog.at_level(logging.WARNING):
        result = plant.check_growth_bound(Box([-2, -3], [4, 1]), np.linspace(-5, 5, 11)[:, None])
    assert result.checked and result.consistent
    assert not caplog.records
    assert result.hand.shape == (3, 4, 2, 2)  # 3 inputs x (box, its centre, 2 halves)
    np.testing.assert_allclose(result.hand, result.derived, rtol=1e-12, atol=1e-12)
    assert result.largest_ratio < 1 + 1e-12


def test_a_too_small_hand_bound_is_reported(caplog):
    plant = Plant("forgetful", _pendulum_field, ("theta", "omega"), ("tau",), Box([-5], [5]),
                  growth_bound=_too_small)
    with caplog.at_level(logging.WARNING, logger="systems.plants.growth_bound_check"):
        result = check_growth_bound(plant, Box([-1, -1], [1, 1]))
    assert result.checked and not result.consistent
    assert result.smaller[:, :, 1, 0].all() and not result.smaller[:, :, 0, 1].any()
    assert result.largest_ratio > 19
    assert "may be unsound" in caplog.text and "L[1, 0]" in caplog.text


def test_nothing_to_check_without_a_hand_bound_or_a_derivable_one(caplog):
    plant = Plant("derived", _pendulum_field, ("theta", "omega"), ("tau",), Box([-5], [5]))
    assert not plant.check_growth_bound(Box([-1, -1], [1, 1])).checked

    def field(x, u):
        return [x[1], u[0] / x[0]]

    hand = Plant("hand", field, ("p", "q"), ("a",), Box([-1], [1]),
                 growth_bound=lambda u, box: np.ones((2, 2)))
    with caplog.at_level(logging.INFO):
        result = hand.check_growth_bound(Box([-1, -1], [1, 1]))
    assert not result.checked and "division" in result.reason
