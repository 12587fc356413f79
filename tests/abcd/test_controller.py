"""Controller: lookup, status, save/load round trip (no pickle), binding to a plant."""

from dataclasses import replace

import numpy as np
import pytest

from systems.abcd import (
    AbstractionOptions,
    Controller,
    PlantAbstractionOptions,
    UniformGrid,
    abstract_plant,
    solve_reach,
    solve_reach_stay,
    solve_safe,
)
from systems.abcd.controller import (
    GUARANTEE_CONTINUOUS,
    GUARANTEE_SAMPLED,
    GUARANTEES,
    STATUS_ACTIVE,
    STATUS_GOAL,
    STATUS_OUTSIDE,
)
from systems.box import Box
from systems.errors import DimensionError, IdentityMismatchError, ParameterError
from systems.plants import Pendulum


def _reach_controller(line_abstraction):
    target = np.zeros(11, dtype=bool)
    target[[9, 10]] = True
    return Controller.from_synthesis(line_abstraction, solve_reach(line_abstraction, target))


def test_lookup_statuses(line_abstraction):
    c = _reach_controller(line_abstraction)
    u, status, value = c.lookup(np.array([[0.31], [0.95], [1.2]]))
    assert status.tolist() == [STATUS_ACTIVE, STATUS_GOAL, STATUS_OUTSIDE]
    assert u[0, 0] == 1.0 and value[0] == 6
    assert u[1, 0] == 0.0  # goal input: the smallest
    assert np.isnan(u[2, 0]) and value[2] == -1


def test_save_load_round_trip(tmp_path, line_abstraction):
    for c in (_reach_controller(line_abstraction),
              Controller.from_synthesis(line_abstraction,
                                        solve_safe(line_abstraction, np.ones(11, dtype=bool)))):
        path = c.save(tmp_path / f"{c.specification}.npz")
        d = Controller.load(path)
        assert d.specification == c.specification and d.grid == c.grid and d.tau == c.tau
        for name in ("inputs", "cells", "value", "input_index", "allowed", "goal_input"):
            np.testing.assert_array_equal(getattr(d, name), getattr(c, name))
        with np.load(path, allow_pickle=False) as data:
            assert "allowed" in data


def test_files_record_the_plant_identity_and_binding_checks_it(tmp_path):
    plant = Pendulum(input_limit=4.0)
    grid = UniformGrid.from_box(Box([3.0, -0.3], [3.3, 0.3]), [0.01, 0.05])
    a = abstract_plant(plant, grid, UniformGrid.from_box(plant.input_box, [2.0]),
                       PlantAbstractionOptions(AbstractionOptions(tau=0.02)))
    target = grid.cells_inside(Box([3.1, -0.1], [3.2, 0.1]))
    c = Controller.from_synthesis(a, solve_reach(a, target))
    loaded = Controller.load(c.save(tmp_path / "c.npz"))
    assert loaded.plant_identity == plant.identity()
    assert loaded.check_plant(plant) == ()
    weak = Pendulum(input_limit=0.1)
    with pytest.raises(IdentityMismatchError, match="input_upper"):
        loaded.check_plant(weak)
    assert "input_box" in loaded.check_plant(weak, allow_identity_mismatch=True)
    # Without a recorded identity (a bare vector field) the inputs are still checked.
    bare = Controller(c.specification, c.grid, c.inputs, c.tau, c.cells, c.value, c.input_index,
                      c.allowed, c.goal_input)
    with pytest.raises(IdentityMismatchError, match="outside"):
        bare.check_plant(weak)


def test_controller_fields_are_validated(line_abstraction):
    c = _reach_controller(line_abstraction)
    with pytest.raises(ParameterError, match="tau must be a finite"):
        Controller(c.specification, c.grid, c.inputs, float("nan"), c.cells, c.value,
                   c.input_index, c.allowed, c.goal_input)
    with pytest.raises(ParameterError, match="specification must be one of"):
        Controller("reach_somewhere", c.grid, c.inputs, c.tau, c.cells, c.value, c.input_index,
                   c.allowed, c.goal_input)
    with pytest.raises(DimensionError, match="value has shape"):
        Controller(c.specification, c.grid, c.inputs, c.tau, c.cells, c.value[:5],
                   c.input_index, c.allowed, c.goal_input)


def test_reach_and_stay_lookup_applies_the_safety_input_in_the_goal(line_abstraction, tmp_path):
    target = np.zeros(11, dtype=bool)
    target[[4, 5, 6]] = True
    c = Controller.from_synthesis(line_abstraction, solve_reach_stay(line_abstraction, target))
    u, status, value = c.lookup(np.array([[0.4], [0.6], [0.1]]))
    assert status.tolist() == [STATUS_GOAL, STATUS_GOAL, STATUS_ACTIVE]
    assert u[:, 0].tolist() == [1.0, -1.0, 1.0] and value.tolist() == [0, 0, 3]
    assert c.num_goal == 3
    d = Controller.load(c.save(tmp_path / "stay.npz"))
    np.testing.assert_array_equal(d.allowed, c.allowed)


def test_the_controller_says_which_guarantee_it_gives_and_keeps_it_through_a_file(tmp_path):
    grid = UniformGrid.from_box(Box([0.0], [1.0]), [0.25])
    sampled = Controller("reach", grid, np.array([[0.0], [1.0]]), 0.5, np.array([1, 2]),
                         np.array([1, 0], dtype=np.int32), np.array([1, -1], dtype=np.int32),
                         np.array([[False, True], [False, False]]), np.array([0.0]))
    inter = replace(sampled, inter_sample=True)
    assert sampled.guarantee == GUARANTEE_SAMPLED and inter.guarantee == GUARANTEE_CONTINUOUS
    assert "t = k tau only" in sampled.guarantee_text
    assert inter.guarantee_text == GUARANTEES[GUARANTEE_CONTINUOUS]
    # Derived from the stored inter_sample flag: a file written without any guarantee field
    # (every file so far) loads with the guarantee it had.
    for controller in (sampled, inter):
        path = controller.save(tmp_path / f"{controller.guarantee}.npz")
        assert "guarantee" not in np.load(path).files
        assert Controller.load(path).guarantee == controller.guarantee
