"""The controller file (``controller_file``): every corrupted field is named."""

import json

import numpy as np
import pytest

from systems.abcd import Controller
from systems.errors import FileFormatError
from tests import hostile_files
from tests.abcd.test_controller import _reach_controller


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
    path = _reach_controller(line_abstraction).save(tmp_path / "c.npz")
    corrupt(path)
    with pytest.raises(FileFormatError, match=match) as info:
        Controller.load(path)
    assert info.value.field == field and info.value.path == str(path)


def test_truncated_and_text_controller_files_name_the_file(tmp_path, line_abstraction):
    path = _reach_controller(line_abstraction).save(tmp_path / "c.npz")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(FileFormatError, match="c.npz: not a readable .npz archive"):
        Controller.load(path)
    text = tmp_path / "notes.npz"
    text.write_text("not an archive")
    with pytest.raises(FileFormatError, match="notes.npz"):
        Controller.load(text)


@pytest.mark.parametrize("variant", hostile_files.VARIANTS)
def test_a_hostile_controller_file_is_refused(tmp_path, line_abstraction, variant):
    good = _reach_controller(line_abstraction).save(tmp_path / "good.npz")
    path, field = hostile_files.variant(variant, good, tmp_path, "value")
    hostile_files.assert_refused(Controller.load, path, field)


@pytest.mark.parametrize("dtype", [np.uint16, np.uint64, np.int8])
def test_allowed_inputs_of_another_dtype_are_refused(tmp_path, line_abstraction, dtype):
    path = _reach_controller(line_abstraction).save(tmp_path / "c.npz")
    hostile_files.member_dtype(path, "allowed", dtype)
    with pytest.raises(FileFormatError, match="'allowed' has dtype") as info:
        Controller.load(path)
    assert info.value.field == "allowed"


def test_an_unused_member_of_a_controller_file_is_never_read(tmp_path, line_abstraction):
    path = _reach_controller(line_abstraction).save(tmp_path / "c.npz")
    hostile_files.unused_member(path, 64 * 2**20)
    assert hostile_files.peak_bytes(Controller.load, path) < 32 * 2**20
