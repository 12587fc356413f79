"""determinize: one input per winning cell by the documented rule, still sound.

Checked on the damped rotor (``rotor_case``, a plant the paper does not have): the rule
applied from the abstraction's transitions equals, cell for cell, the synthesis run with
|u|^2 as its tie-break followed by the rule on the allowed inputs -- two independent
routes to the same choice -- and verify_controller finds the determinized controllers sound.
"""

import numpy as np
import pytest

from systems.abcd import Controller, solve_reach, verify_controller
from systems.abcd.determinize import (
    NO_CANDIDATE,
    choose,
    determinize,
    input_effort,
    successor_values,
)
from systems.errors import IdentityMismatchError, SolverFailedError
from tests.abcd.rotor_case import DISTURBANCE, rotor_abstraction, rotor_controller


def test_choose_takes_least_value_then_effort_then_index():
    candidates = np.array([[True, True, True, False],
                           [True, True, True, True],
                           [False, False, False, False],
                           [False, True, True, False]])
    effort = np.array([1.0, 0.0, 0.0, 4.0])
    value = np.array([[3, 3, 2, 0], [1, 1, 1, 1], [0, 0, 0, 0], [5, 5, 5, 5]])
    np.testing.assert_array_equal(choose(candidates, effort, value), [2, 1, -1, 1])
    np.testing.assert_array_equal(choose(candidates, effort), [1, 1, -1, 1])
    np.testing.assert_array_equal(choose(candidates, np.zeros(4)), [0, 0, -1, 1])


@pytest.mark.parametrize("specification", ["reach_avoid", "reach_avoid_stay"])
def test_rule_from_transitions_equals_synthesis_with_effort_tie_break(specification):
    _, _, a, _, _ = rotor_abstraction()
    by_index = rotor_controller(specification)
    by_effort = rotor_controller(specification, input_cost=True)
    from_transitions = determinize(by_index, a)
    from_allowed = determinize(by_effort)
    np.testing.assert_array_equal(from_transitions.input_index, from_allowed.input_index)
    # The rule changes inputs (the index tie-break is not least effort) ...
    assert np.count_nonzero(from_transitions.input_index != by_index.input_index) > 10
    # ... never the value: every chosen input brings the worst case one step closer.
    successor = successor_values(by_index, a)
    rows = np.flatnonzero(from_transitions.value > 0)
    chosen = successor[rows, from_transitions.input_index[rows]]
    np.testing.assert_array_equal(chosen, from_transitions.value[rows] - 1)
    effort = input_effort(a.inputs)
    optimal = successor[rows] == chosen[:, None]
    least = np.where(optimal, effort[None, :], np.inf).min(axis=1)
    np.testing.assert_array_equal(effort[from_transitions.input_index[rows]], least)


@pytest.mark.parametrize("specification", ["reach_avoid", "reach_avoid_stay", "safe"])
def test_determinized_controllers_verify(specification):
    plant, _, a, _, _ = rotor_abstraction()
    c = rotor_controller(specification)
    single = determinize(c, a)
    assert np.all(single.allowed.sum(axis=1) == (single.input_index >= 0))
    assert np.all(single.allowed <= c.allowed | (single.value > 0)[:, None])
    if specification == "safe":  # a set-valued controller: the least effort allowed input
        assert np.any(c.allowed.sum(axis=1) > 1)
        np.testing.assert_array_equal(single.input_index, determinize(c).input_index)
    v = verify_controller(plant, a, single, samples=400, disturbance=DISTURBANCE,
                          rng=np.random.default_rng(3))
    assert v.passed, v.by_kind


def test_wrong_abstraction_and_wrong_game_are_refused(line_abstraction):
    _, _, a, _, _ = rotor_abstraction()
    with pytest.raises(IdentityMismatchError, match="not synthesized on this abstraction"):
        determinize(rotor_controller("reach_avoid"), line_abstraction)
    target = np.zeros(11, dtype=bool)
    target[[9, 10]] = True
    c = Controller.from_synthesis(line_abstraction, solve_reach(line_abstraction, target))
    # Every value above 1 lowered to 1: those cells have no input of successor value 0.
    inflated = Controller(c.specification, c.grid, c.inputs, c.tau, c.cells,
                          np.where(c.value > 0, 1, 0).astype(np.int32), c.input_index,
                          c.allowed, c.goal_input)
    with pytest.raises(SolverFailedError, match="no candidate input"):
        determinize(inflated, line_abstraction)
    assert successor_values(c, line_abstraction).max() == NO_CANDIDATE
