"""Kinematic unicycle (eq. 4.3.4)."""

import numpy as np

from systems.plants import Unicycle

EXACT = 1e-12


def test_dynamics_at_hand_computed_points():
    p = Unicycle()
    np.testing.assert_allclose(p.f([0, 0, np.pi / 2], [1.5, 0.3]), [0, 1.5, 0.3], atol=EXACT)
    np.testing.assert_allclose(p.f([5, 2, 0.0], [-2.0, 0.0]), [-2.0, 0, 0], atol=EXACT)


def test_input_bounds_are_the_papers():
    p = Unicycle()
    np.testing.assert_allclose(p.input_box.lower, [-2.4, -2.4])
    np.testing.assert_allclose(p.input_box.upper, [2.4, 2.4])
    assert p.input_names == ("v", "omega")


def test_any_heading_with_zero_speed_is_an_equilibrium():
    A, B = Unicycle().linearize([1.0, 2.0, 0.7], [0.0, 0.0])
    np.testing.assert_allclose(A, np.zeros((3, 3)), atol=EXACT)
    np.testing.assert_allclose(B, [[np.cos(0.7), 0], [np.sin(0.7), 0], [0, 1]], atol=EXACT)
