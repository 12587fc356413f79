"""GAMARA's tube (eq. 4.2.1-4.2.2): cells, goal, state-box fit."""

import numpy as np
import pytest

from systems.abcd.catalog import unicycle_reference
from systems.abcd.tube import TubeOptions, build_tube
from systems.box import Box
from systems.errors import DimensionError, ParameterError


def test_straight_reference_tube_is_a_box_of_the_right_size():
    reference = unicycle_reference(1.0, 1.03)
    tube = build_tube(reference, TubeOptions(eta=[0.025, 0.025, 0.03], radius_cells=[7, 7, 7],
                                             node_spacing=0.1))
    # Cells meeting x_ref(t_k) +- 7 eta: 15 per dimension across (centres on multiples of eta).
    assert tube.grid.counts[0] == 15 and tube.grid.counts[2] == 15
    assert tube.domain.all()
    assert tube.contains(reference.states[:, [0, -1]].T).all()
    assert not tube.contains(np.array([[0.3, 0.5, np.pi / 2]]))[0]
    goal_centers = tube.grid.centers(np.flatnonzero(tube.goal))
    assert tube.goal_box.contains(goal_centers).all()
    np.testing.assert_allclose(tube.delta, [0.175, 0.175, 0.21])


def test_tube_leaving_the_state_box_is_refused_and_bounding_box_works():
    reference = unicycle_reference(1.0, 1.03)
    options = TubeOptions(eta=[0.025, 0.025, 0.03], radius_cells=[2, 2, 2], node_spacing=0.1)
    with pytest.raises(ParameterError, match="leaves the state box"):
        build_tube(reference, options, Box([-1, -1, 0], [1, 0.5, 3]))
    inside = build_tube(reference, options, Box([-1, -1, 0], [1, 2, 3]))
    assert inside.num_cells == build_tube(reference, options).num_cells


def test_bad_tube_options():
    with pytest.raises(ParameterError, match="TubeOptions.eta must not be NaN or inf"):
        TubeOptions(eta=np.nan, radius_cells=[1], node_spacing=0.1)
    with pytest.raises(ParameterError):
        TubeOptions(eta=[0.1, -0.1], radius_cells=[1, 1], node_spacing=0.1)
    with pytest.raises(DimensionError):
        TubeOptions(eta=[0.1, 0.1], radius_cells=[1], node_spacing=0.1)
    with pytest.raises(DimensionError):
        build_tube(unicycle_reference(1.0, 1.0),
                   TubeOptions(eta=[0.1, 0.1], radius_cells=[1, 1], node_spacing=0.1))


_TINY_SPACING = """
from systems.abcd.catalog import unicycle_reference
from systems.abcd.tube import TubeOptions, build_tube
from systems.errors import ParameterError
try:
    options = TubeOptions(eta=[0.025, 0.025, 0.03], radius_cells=[7, 7, 7], node_spacing=1e-9)
    build_tube(unicycle_reference(1.0, 1.03), options)
except ParameterError as error:
    print("refused:", error)
"""


def test_a_tiny_node_spacing_is_refused_with_its_cost():
    """node_spacing = 1e-9 ran for more than 60 s; now refused at once, naming the count.

    Run in a subprocess whose timeout is a hang guard, so a regression fails instead of hanging.
    """
    import subprocess
    import sys
    from pathlib import Path

    done = subprocess.run([sys.executable, "-c", _TINY_SPACING], capture_output=True, text=True,
                          timeout=300, cwd=Path(__file__).resolve().parents[2])
    assert done.returncode == 0, done.stderr[-2000:]
    assert "refused:" in done.stdout and "1.03e+09 nodes" in done.stdout
    assert "use node_spacing = tau" in done.stdout


@pytest.mark.parametrize("arguments, match", [
    ({"node_spacing": float("nan")}, "node_spacing must be a finite"),
    ({"node_spacing": float("inf")}, "node_spacing must be a finite"),
    ({"radius_cells": [1.5, 1, 1]}, "radius_cells.0. must be an integer"),
    ({"eta": [0.1, np.nan, 0.1]}, "eta must not contain NaN"),
    ({"t_start": float("nan")}, "t_start must be a finite"),
])
def test_tube_options_are_validated(arguments, match):
    values = {"eta": [0.1, 0.1, 0.1], "radius_cells": [1, 1, 1], "node_spacing": 0.1, **arguments}
    with pytest.raises(ParameterError, match=match):
        TubeOptions(**values)
