"""The shared .npz format: header, kind, version, field checks, identity, hostile files."""

import re

import numpy as np
import pytest

from systems.errors import FileFormatError, IdentityMismatchError, MemoryLimitError, ParameterError
from systems.fileformat import check_identity, load_arrays, save_arrays
from systems.plants import Pendulum, PendulumParameters
from tests import hostile_files

IDENTITY = {"kind": "plant", "plant": "test"}


def test_round_trip_with_header_and_identity(tmp_path):
    identity = Pendulum().identity()
    path = save_arrays(tmp_path / "thing", "thing", 1, {"a": np.arange(3.0), "s": np.array("x")},
                       identity)
    assert path.suffix == ".npz"
    stored = load_arrays(path, "thing", (1,), {"a": 1, "s": 0})
    np.testing.assert_array_equal(stored.array("a", shape=(3,)), [0.0, 1.0, 2.0])
    assert stored.text("s", ("x", "y")) == "x"
    assert stored.identity == identity


def test_kind_version_and_missing_header_are_refused(tmp_path):
    path = save_arrays(tmp_path / "c.npz", "controller", 99, {"a": np.zeros(1)}, IDENTITY)
    with pytest.raises(FileFormatError, match="holds a 'controller', not a 'reference'"):
        load_arrays(path, "reference", (1,), {"a": 1})
    with pytest.raises(FileFormatError, match="version 99 is not supported"):
        load_arrays(path, "controller", (1,), {"a": 1})
    plain = tmp_path / "plain.npz"
    np.savez(plain, a=np.zeros(1))
    with pytest.raises(FileFormatError, match="no '__format__' header") as info:
        load_arrays(plain, "controller", (1,), {"a": 1})
    assert info.value.path == str(plain)


def test_truncated_and_text_files_name_the_file(tmp_path):
    path = save_arrays(tmp_path / "c.npz", "controller", 1, {"a": np.zeros(1000)}, IDENTITY)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(FileFormatError, match="c.npz: not a readable .npz archive"):
        load_arrays(path, "controller", (1,), {"a": 1})
    text = tmp_path / "notes.npz"
    text.write_text("hello")
    with pytest.raises(FileFormatError, match="notes.npz"):
        load_arrays(text, "controller", (1,), {"a": 1})
    with pytest.raises(FileFormatError, match="no such file"):
        load_arrays(tmp_path / "absent.npz", "controller", (1,), {"a": 1})


def test_field_checks_name_the_field(tmp_path):
    path = save_arrays(tmp_path / "c.npz", "controller", 1,
                       {"tau": np.array(-1.0), "value": np.array([1, 2]),
                        "bad": np.array([np.nan]), "spec": np.array("bogus")}, IDENTITY)
    stored = load_arrays(path, "controller", (1,), {"tau": 0, "value": 1, "bad": 1, "spec": 0,
                                                    "missing": None})
    with pytest.raises(FileFormatError, match="'tau' is -1.0, expected > 0") as info:
        stored.real("tau", positive=True)
    assert info.value.field == "tau"
    with pytest.raises(FileFormatError, match=r"'value' has shape \(2,\), expected \(5,\)"):
        stored.array("value", kind="i", shape=(5,))
    with pytest.raises(FileFormatError, match="'bad' holds NaN"):
        stored.array("bad")
    with pytest.raises(FileFormatError, match="'spec' is 'bogus'"):
        stored.text("spec", ("reach", "safe"))
    with pytest.raises(FileFormatError, match="'missing' is missing"):
        stored.array("missing")


def test_identity_mismatch_names_the_differences():
    light, heavy = Pendulum().identity(), Pendulum(PendulumParameters(mass=2.0)).identity()
    assert check_identity(light, Pendulum().identity(), "tracker") == ()
    assert check_identity(light, {}, "tracker") == ()
    with pytest.raises(IdentityMismatchError, match="dynamics_sha256") as info:
        check_identity(light, heavy, "tracker")
    assert info.value.differences == ("dynamics_sha256",)
    bounds = Pendulum(input_limit=0.1).identity()
    assert set(check_identity(light, bounds, "controller", allow_mismatch=True)) >= {
        "input_lower", "input_upper"}


# -- hostile files: each refused with FileFormatError before anything big is read -----------

MEMBERS = {"a": 1, "s": 0}


def _saved(tmp_path):
    return save_arrays(tmp_path / "good.npz", "thing", 1,
                       {"a": np.arange(3.0), "s": np.array("x")}, IDENTITY)


def _load(path, **kwargs):
    return load_arrays(path, "thing", (1,), MEMBERS, **kwargs)


@pytest.mark.parametrize("variant", hostile_files.VARIANTS)
def test_hostile_files_are_refused_naming_file_and_field(tmp_path, variant):
    path, field = hostile_files.variant(variant, _saved(tmp_path), tmp_path, "a")
    hostile_files.assert_refused(_load, path, field)


def test_the_refusals_say_what_is_wrong(tmp_path):
    good = _saved(tmp_path)
    for variant, match in (("single_array", "holds a single .npy array"),
                           ("huge_member", r"'a' declares shape \(1000000000000,\)"),
                           ("empty_identity", "records no identity"),
                           ("named_pipe", "not a regular file .it is a named pipe")):
        path, _ = hostile_files.variant(variant, good, tmp_path, "a")
        error = hostile_files.load_without_blocking(_load, path)
        assert isinstance(error, FileFormatError) and re.search(match, str(error)), error
        path.unlink()
    with pytest.raises(FileFormatError, match="not a regular file .it is a directory"):
        _load(tmp_path)


def test_an_unused_member_is_never_decompressed(tmp_path):
    path = _saved(tmp_path)
    hostile_files.unused_member(path, 64 * 2**20)
    assert hostile_files.peak_bytes(_load, path) < 16 * 2**20
    assert not _load(path).has("padding")


def test_a_member_is_checked_against_its_expected_dimensions_before_it_is_read(tmp_path):
    path = save_arrays(tmp_path / "c.npz", "thing", 1,
                       {"a": np.arange(3.0), "s": np.zeros(10**6)}, IDENTITY)
    with pytest.raises(FileFormatError, match=r"'s' declares shape \(1000000,\), expected 0"
                       ) as info:
        _load(path)
    assert info.value.field == "s"


def test_members_larger_than_the_limit_are_refused_before_they_are_read(tmp_path):
    with pytest.raises(MemoryLimitError, match="largest 'a'"):
        _load(_saved(tmp_path), max_bytes=16)


def test_an_empty_or_malformed_identity_is_refused_on_save_and_on_load(tmp_path):
    with pytest.raises(ParameterError, match="empty identity"):
        save_arrays(tmp_path / "c.npz", "thing", 1, {"a": np.zeros(1)}, {})
    path = _saved(tmp_path)
    hostile_files.header_identity(path, ["not", "an", "object"])
    with pytest.raises(FileFormatError, match="records no identity") as info:
        _load(path)
    assert info.value.field == "identity"
