"""The abstraction file (``abstraction_file``): every corrupted field is named."""

import numpy as np
import pytest

from systems.abcd import Abstraction
from systems.errors import FileFormatError
from tests import hostile_files
from tests.abcd.test_controller_file import _header, _live_offsets, _rewrite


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
    path = line_abstraction.save(tmp_path / "a.npz")
    corrupt(path)
    with pytest.raises(FileFormatError) as info:
        Abstraction.load(path)
    assert info.value.field == field, info.value


@pytest.mark.parametrize("variant", hostile_files.VARIANTS)
def test_a_hostile_abstraction_file_is_refused(tmp_path, line_abstraction, variant):
    good = line_abstraction.save(tmp_path / "good.npz")
    path, field = hostile_files.variant(variant, good, tmp_path, "domain_cells")
    hostile_files.assert_refused(Abstraction.load, path, field)


def test_an_unused_member_of_an_abstraction_file_is_never_read(tmp_path, line_abstraction):
    path = line_abstraction.save(tmp_path / "a.npz")
    hostile_files.unused_member(path, 64 * 2**20)
    assert hostile_files.peak_bytes(Abstraction.load, path) < 32 * 2**20
