"""Reference: save/load round trip, trajectories, slopes that jump with a held input."""

import dataclasses

import numpy as np
import pytest

from studies.problems import pendulum_swing_up
from systems.errors import DimensionError
from systems.trajopt import (
    CollocationOptions,
    MultipleShootingOptions,
    Reference,
    solve_trajectory,
)


@pytest.mark.parametrize("options", [CollocationOptions(), MultipleShootingOptions()])
def test_save_load_round_trip_is_exact(tmp_path, options):
    reference = solve_trajectory(pendulum_swing_up(num_segments=8, fixed_time=True), options)
    loaded = Reference.load(reference.save(tmp_path / "ref.npz"))
    for f in dataclasses.fields(Reference):
        a, b = getattr(reference, f.name), getattr(loaded, f.name)
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b)
        else:
            assert a == b or (np.isnan(a) and np.isnan(b)), f.name
    t = np.linspace(0, reference.t_f, 37)
    np.testing.assert_array_equal(loaded.x(t), reference.x(t))
    np.testing.assert_array_equal(loaded.u(t), reference.u(t))


def test_held_input_reference_has_one_sided_slopes():
    reference = solve_trajectory(pendulum_swing_up(num_segments=8, fixed_time=True),
                                 MultipleShootingOptions(substeps=2))
    assert reference.has_slope_jumps
    x = reference.state_trajectory()
    xdot = x.derivative(1)
    k = 2  # a segment boundary (2 substeps per segment)
    t = reference.times[k]
    np.testing.assert_allclose(xdot.value(t - 1e-9).ravel(), reference.left_state_derivatives[:, k],
                               atol=1e-5)
    np.testing.assert_allclose(xdot.value(t + 1e-9).ravel(), reference.state_derivatives[:, k],
                               atol=1e-5)
    np.testing.assert_allclose(x.value(t).ravel(), reference.states[:, k], atol=1e-12)


def test_bad_shapes_raise():
    with pytest.raises(DimensionError, match="left_state_derivatives"):
        Reference(times=np.array([0.0, 1.0]), states=np.zeros((2, 2)),
                  state_derivatives=np.zeros((2, 2)), inputs=np.zeros((1, 2)),
                  left_state_derivatives=np.zeros((3, 2)))
