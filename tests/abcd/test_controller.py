"""Controller: lookup, status, save/load round trip (no pickle)."""

import numpy as np
import pytest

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


# -- files: every corrupted field is named -------------------------------------------------------

def _rewrite(path, **changes):
    """Rewrite an .npz keeping its header, with fields replaced (None deletes)."""
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    for key, value in changes.items():
        if value is None:
            arrays.pop(key)
        else:
            arrays[key] = value
    np.savez(path, **arrays)


def _header(path, identity=None, **changes):
    import json

    with np.load(path, allow_pickle=False) as data:
        header = json.loads(str(data["__format__"]))
    header.update(changes)
    header["identity"].update(identity or {})
    _rewrite(path, __format__=np.array(json.dumps(header)))


def _live_offsets(path, value):
    """Move every non-empty post by ``value`` cells (outside the grid for the line)."""
    with np.load(path, allow_pickle=False) as data:
        offset, extent = data["post_offset"].copy(), data["post_extent"]
    offset[extent[:, 0] > 0] += value
    _rewrite(path, post_offset=offset)


@pytest.mark.parametrize("corrupt, field, match", [
    (lambda p: _header(p, format_version=99), "format_version", "version 99 is not supported"),
    (lambda p: _header(p, kind="reference"), "kind", "holds a 'reference'"),
    (lambda p: _rewrite(p, value=np.arange(5, dtype=np.int32)), "value", "has shape"),
    (lambda p: _rewrite(p, input_index=np.full(11, 99, dtype=np.int32)), "input_index",
     "above its upper bound 2"),
    (lambda p: _rewrite(p, tau=np.array(-1.0)), "tau", "is -1.0, expected > 0"),
    (lambda p: _rewrite(p, specification=np.array("bogus")), "specification", "'bogus'"),
    (lambda p: _rewrite(p, cells=np.arange(11)[::-1].copy()), "cells", "strictly increasing"),
    (lambda p: _rewrite(p, cells=np.arange(11) + 5), "cells", "above its upper bound 10"),
    (lambda p: _rewrite(p, goal_input=np.array([np.nan])), "goal_input", "NaN"),
    (lambda p: _rewrite(p, grid_eta=np.array([-0.1])), "grid_eta", "expected > 0"),
    (lambda p: _rewrite(p, input_index=np.full(11, -1, dtype=np.int32)), "input_index",
     "needs an input"),
    (lambda p: _rewrite(p, allowed_columns=np.array(7)), "allowed_columns", "has 3 inputs"),
])
def test_a_corrupted_controller_file_names_the_field(tmp_path, line_abstraction, corrupt, field,
                                                     match):
    from systems.errors import FileFormatError

    path = _reach_controller(line_abstraction).save(tmp_path / "c.npz")
    corrupt(path)
    with pytest.raises(FileFormatError, match=match) as info:
        Controller.load(path)
    assert info.value.field == field and info.value.path == str(path)


def test_truncated_and_text_controller_files_name_the_file(tmp_path, line_abstraction):
    from systems.errors import FileFormatError

    path = _reach_controller(line_abstraction).save(tmp_path / "c.npz")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(FileFormatError, match="c.npz: not a readable .npz archive"):
        Controller.load(path)
    text = tmp_path / "notes.npz"
    text.write_text("not an archive")
    with pytest.raises(FileFormatError, match="notes.npz"):
        Controller.load(text)


@pytest.mark.parametrize("corrupt, field", [
    (lambda p: _rewrite(p, post_extent=np.zeros((5, 1), dtype=np.uint16)), "post_extent"),
    (lambda p: _rewrite(p, num_transitions=np.array(7)), "num_transitions"),
    (lambda p: _rewrite(p, post_offset=np.full((33, 1), 40, dtype=np.int16)), "post_offset"),
    (lambda p: _live_offsets(p, 20), "post_offset"),
    (lambda p: _rewrite(p, domain_cells=np.arange(11) * 2), "domain_cells"),
    (lambda p: _rewrite(p, radii=np.array([[np.nan]] * 3)), "radii"),
    (lambda p: _header(p, identity={"tau": 0.5}), "tau"),
])
def test_a_corrupted_abstraction_file_names_the_field(tmp_path, line_abstraction, corrupt, field):
    from systems.abcd import Abstraction
    from systems.errors import FileFormatError

    path = line_abstraction.save(tmp_path / "a.npz")
    corrupt(path)
    with pytest.raises(FileFormatError) as info:
        Abstraction.load(path)
    assert info.value.field == field, info.value


def test_files_record_the_plant_identity_and_binding_checks_it(tmp_path):
    from systems.abcd import (
        AbstractionOptions,
        PlantAbstractionOptions,
        UniformGrid,
        abstract_plant,
    )
    from systems.box import Box
    from systems.errors import IdentityMismatchError
    from systems.plants import Pendulum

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
    from systems.errors import DimensionError, ParameterError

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
    from systems.abcd import solve_reach_stay

    target = np.zeros(11, dtype=bool)
    target[[4, 5, 6]] = True
    c = Controller.from_synthesis(line_abstraction, solve_reach_stay(line_abstraction, target))
    u, status, value = c.lookup(np.array([[0.4], [0.6], [0.1]]))
    assert status.tolist() == [STATUS_GOAL, STATUS_GOAL, STATUS_ACTIVE]
    assert u[:, 0].tolist() == [1.0, -1.0, 1.0] and value.tolist() == [0, 0, 3]
    assert c.num_goal == 3
    d = Controller.load(c.save(tmp_path / "stay.npz"))
    np.testing.assert_array_equal(d.allowed, c.allowed)
