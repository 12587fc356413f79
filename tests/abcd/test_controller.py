"""Controller: lookup, status, save/load round trip (no pickle)."""

import numpy as np

from systems.abcd import Controller, solve_reach, solve_safe
from systems.abcd.controller import STATUS_ACTIVE, STATUS_GOAL, STATUS_OUTSIDE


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
