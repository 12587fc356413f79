"""Automaton-carrying controllers determinized and stored compactly (the damped rotor,
``rotor_case``: a sequence and a recurrence over two regions, a plant the paper does not have).

The rule applied on the product from the transitions equals the product synthesis with
|u|^2 as its tie-break (co-safe; on a Büchi task's accepting states the rule prefers the least
successor value, so there it is checked for what it promises); the determinized sequence
controller passes ``verify_controller``'s run check of the specification; the compact tables
answer start, advance and lookup as the controller on random (q, x), decode back to it,
are smaller than its arrays, and round-trip through their checked file.
"""

import numpy as np
import pytest

from systems.abcd import sequence, verify_controller
from systems.abcd.compact_product_controller import CompactProductController
from systems.abcd.determinize import (
    NO_CANDIDATE,
    determinize_product,
    input_effort,
    post_maxima,
)
from systems.errors import FileFormatError
from tests.abcd.rotor_case import (
    DISTURBANCE,
    OBSTACLE_REGION,
    SEEK_A,
    SEEK_B,
    random_states,
    rotor_abstraction,
    rotor_product_controller,
)
from tests.abcd.test_compact_controller import rewrite_member


def _case(condition):
    plant, grid, a, _, _ = rotor_abstraction(periodic=condition == "buchi")
    return plant, grid, a, rotor_product_controller(condition)


def test_sequence_rule_equals_the_synthesis_with_effort_and_verifies():
    plant, _, a, c = _case("co_safe")
    single = determinize_product(c, a)
    np.testing.assert_array_equal(single.input_index,
                                  rotor_product_controller("co_safe", True).input_index)
    assert np.count_nonzero(single.input_index != c.input_index) > 10
    v = verify_controller(plant, a, single, samples=60, disturbance=DISTURBANCE,
                          rng=np.random.default_rng(4),
                          specification=sequence([SEEK_A, SEEK_B], avoid=[OBSTACLE_REGION]))
    assert v.passed and v.runs == 60, v.summary()


def test_recurrence_rule_keeps_its_promise_on_the_product():
    _, _, a, c = _case("buchi")
    single = determinize_product(c, a)
    effort = input_effort(a.inputs)
    columns = np.arange(c.cells.size)
    for q in range(c.num_states):
        rows = np.flatnonzero(c.value[q] >= 0)
        successor = c.value[c.next_state[q].astype(np.int64), columns].astype(np.int64)
        maxima = post_maxima(c.cells, successor, a, c.cells, rows)
        chosen = maxima[np.arange(rows.size), single.input_index[q, rows]]
        value = c.value[q, rows]
        assert np.all(chosen[value > 0] <= value[value > 0] - 1)
        assert np.all(chosen < NO_CANDIDATE)  # accepting visits: every successor wins
        best = np.where(maxima == chosen[:, None], effort[None, :], np.inf).min(axis=1)
        np.testing.assert_array_equal(effort[single.input_index[q, rows]], best)


@pytest.mark.parametrize("condition", ["co_safe", "buchi"])
def test_compact_tables_answer_as_the_controller(condition):
    _, grid, a, c = _case(condition)
    single = determinize_product(c, a)
    rng = np.random.default_rng(7)
    states = random_states(grid, 3000, rng)
    q = rng.integers(-1, c.num_states, size=len(states))
    for encoding in ("smallest", "dense", "runs"):
        compact = CompactProductController.from_controller(c, a, encoding)
        np.testing.assert_array_equal(compact.start(states), single.start(states))
        np.testing.assert_array_equal(compact.advance(q, states), single.advance(q, states))
        for expected, got in zip(single.lookup(states, q), compact.lookup(states, q),
                                 strict=True):
            np.testing.assert_array_equal(expected, got)
        back = compact.to_controller()
        for name in ("cells", "next_state", "value", "input_index", "accepting"):
            np.testing.assert_array_equal(getattr(back, name), getattr(single, name))
    sizes = compact.sizes(c)
    assert sizes["compact_bytes"] < sizes["dense_bytes"] < sizes["list_bytes"]
    assert sizes["label_classes"] == len(np.unique(c.next_state.T, axis=0))


def test_file_round_trip_and_refusals(tmp_path):
    plant, grid, a, c = _case("co_safe")
    compact = CompactProductController.from_controller(c, a, "runs")
    path = compact.save(tmp_path / "product")
    loaded = CompactProductController.load(path)
    assert (loaded.description, loaded.condition, loaded.initial_state) == (
        c.description, c.condition, c.initial_state)
    assert loaded.plant_identity == plant.identity()
    states = random_states(grid, 500, np.random.default_rng(8))
    np.testing.assert_array_equal(loaded.start(states), compact.start(states))
    for field, change, message in (("transitions", lambda v: v + np.uint8(9), "upper bound"),
                                   ("classes_entries", lambda v: v + np.uint8(50), "upper"),
                                   ("condition", lambda v: np.array("buchi"), "identity"),
                                   ("accepting", lambda v: v[:0], "no automaton state")):
        bad = compact.save(tmp_path / f"bad_{field}")
        rewrite_member(bad, field, change)
        with pytest.raises(FileFormatError, match=message) as error:
            CompactProductController.load(bad)
        assert error.value.field == field
