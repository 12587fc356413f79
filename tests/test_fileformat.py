"""The shared .npz format: header, kind, version, field checks, identity."""

import numpy as np
import pytest

from systems.errors import FileFormatError, IdentityMismatchError
from systems.fileformat import check_identity, load_arrays, save_arrays
from systems.plants import Pendulum, PendulumParameters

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
