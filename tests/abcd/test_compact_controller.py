"""CompactController: the determinized controller in two encoded tables; lookup, sizes, files.

On the damped rotor (``rotor_case``, not in the paper): the compact lookup equals the
determinized Controller's lookup on thousands of random states inside, outside and around
the grid (the periodic angle wrapped), decoding gives that Controller back, the tables are
smaller than the list form, and the file round-trips with its identity or is refused.
"""

import io
import zipfile

import numpy as np
import pytest

from systems.abcd.compact_controller import CompactController
from systems.abcd.determinize import determinize
from systems.errors import FileFormatError
from tests import hostile_files
from tests.abcd.rotor_case import random_states, rotor_abstraction, rotor_controller

SPECIFICATIONS = ["reach_avoid", "reach_avoid_stay", "safe"]


def rewrite_member(path, name, change):
    """Member ``name`` of the archive at ``path`` replaced by ``change(value)``."""
    with zipfile.ZipFile(path) as archive:
        entries = {n: archive.read(n) for n in archive.namelist()}
    value = np.lib.format.read_array(io.BytesIO(entries[f"{name}.npy"]))
    stream = io.BytesIO()
    np.lib.format.write_array(stream, change(value))
    entries[f"{name}.npy"] = stream.getvalue()
    with zipfile.ZipFile(path, "w") as archive:
        for n, data in entries.items():
            archive.writestr(n, data)


def assert_same_lookup(expected, got):
    for e, g in zip(expected, got, strict=True):
        np.testing.assert_array_equal(e, g)


@pytest.mark.parametrize("specification", SPECIFICATIONS)
def test_compact_lookup_is_the_determinized_controllers(specification):
    _, grid, a, _, _ = rotor_abstraction()
    c = rotor_controller(specification)
    single = determinize(c, a)
    states = random_states(grid, 4000, np.random.default_rng(5))
    for encoding in ("smallest", "dense", "runs"):
        compact = CompactController.from_controller(c, a, encoding)
        assert_same_lookup(single.lookup(states), compact.lookup(states))
        back = compact.to_controller()
        for name in ("cells", "value", "input_index", "allowed", "goal_input", "inputs"):
            np.testing.assert_array_equal(getattr(back, name), getattr(single, name))
        assert (back.specification, back.grid, back.tau) == (c.specification, c.grid, c.tau)
    status = single.lookup(states)[1]
    assert {-1, 0}.issubset(set(status.tolist()))


@pytest.mark.parametrize("specification", SPECIFICATIONS)
def test_tables_are_smaller_than_the_list_form(specification):
    _, _, a, _, _ = rotor_abstraction()
    c = rotor_controller(specification)
    compact = CompactController.from_controller(c, a)
    sizes = compact.sizes(c)
    assert sizes["compact_bytes"] <= sizes["dense_bytes"] < sizes["list_bytes"]
    assert sizes["list_bytes"] == (c.cells.nbytes + c.value.nbytes + c.input_index.nbytes
                                   + c.num_winning * ((c.inputs.shape[0] + 7) // 8))
    assert sizes["symbol_dtype"] == "uint8" and sizes["winning_cells"] == c.num_winning
    dense = CompactController.from_controller(c, a, "dense")
    runs = CompactController.from_controller(c, a, "runs")
    assert compact.nbytes == (min(dense.symbols.nbytes, runs.symbols.nbytes)
                              + min(dense.values.nbytes, runs.values.nbytes))


def test_file_round_trip_keeps_tables_and_identity(tmp_path):
    plant, grid, a, _, _ = rotor_abstraction()
    compact = CompactController.from_controller(rotor_controller("reach_avoid_stay"), a)
    loaded = CompactController.load(compact.save(tmp_path / "compact"))
    assert loaded.plant_identity == plant.identity() == compact.plant_identity
    assert (loaded.rule, loaded.specification, loaded.grid) == (compact.rule,
                                                               compact.specification, grid)
    for name in ("symbols", "values"):
        original, read = getattr(compact, name), getattr(loaded, name)
        assert read.encoding == original.encoding
        np.testing.assert_array_equal(read.starts, original.starts)
        np.testing.assert_array_equal(read.entries, original.entries)
    states = random_states(grid, 1000, np.random.default_rng(6))
    assert_same_lookup(compact.lookup(states), loaded.lookup(states))


@pytest.mark.parametrize("field, value, message", [
    ("symbols_entries", lambda v: v + np.uint8(200), "above its upper bound"),
    ("symbols_starts", lambda v: v[::-1].copy(), "start at position 0|strictly increasing"),
    ("window_counts", lambda v: v + 100, "leave the grid"),
    ("values_size", lambda v: np.array(int(v) + 1), "window's"),
    ("rule", lambda v: np.array("most effort"), "header identity"),
])
def test_damaged_files_are_refused_naming_the_field(tmp_path, field, value, message):
    _, _, a, _, _ = rotor_abstraction()
    compact = CompactController.from_controller(rotor_controller("reach_avoid"), a, "runs")
    path = compact.save(tmp_path / "compact")
    rewrite_member(path, field, value)
    with pytest.raises(FileFormatError, match=message) as error:
        CompactController.load(path)
    assert error.value.field == field


@pytest.mark.parametrize("variant", hostile_files.VARIANTS)
def test_a_hostile_compact_file_is_refused(tmp_path, variant):
    _, _, a, _, _ = rotor_abstraction()
    good = CompactController.from_controller(rotor_controller("safe"), a, "dense").save(
        tmp_path / "good")
    path, field = hostile_files.variant(variant, good, tmp_path, "values_entries")
    hostile_files.assert_refused(CompactController.load, path, field)
