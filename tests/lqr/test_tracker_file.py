"""The tracker's .npz: kind, version, identity, and every field checked on load."""

import gc
import json
import os
import warnings

import numpy as np
import pytest

from systems.errors import FileFormatError
from systems.fileformat import HEADER
from systems.lqr.tracker import TwoStageTracker, TwoStageTrackerOptions, design_two_stage_tracker
from systems.lqr.tracker_file import KIND
from tests import hostile_files

Q = np.diag([10.0, 1.0])
R = np.array([[20.0]])


@pytest.fixture(scope="module")
def saved(pendulum, swing_up, tmp_path_factory):
    tracker = design_two_stage_tracker(pendulum, swing_up, TwoStageTrackerOptions(Q=Q, R=R))
    return tracker, tracker.save(tmp_path_factory.mktemp("trackers") / "tracker")


def _open_files(under) -> list[str]:
    """Paths under ``under`` that this process holds open (Linux /proc)."""
    paths = []
    for fd in os.listdir("/proc/self/fd"):
        try:
            paths.append(os.readlink(f"/proc/self/fd/{fd}"))
        except OSError:  # the descriptor listdir itself used
            continue
    return [p for p in paths if p.startswith(str(under))]


@pytest.mark.parametrize("keep", [0, 1000, -200])
def test_a_truncated_tracker_file_is_closed_on_the_error_path(saved, tmp_path, keep):
    _, path = saved
    data = path.read_bytes()
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(data[:keep])  # empty, cut in the middle, cut before the index
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ResourceWarning)
        with pytest.raises(FileFormatError, match="truncated.npz") as info:
            TwoStageTracker.load(truncated)
        assert _open_files(tmp_path) == []  # closed even while the error is alive
        del info
        gc.collect()
    assert [str(w.message) for w in caught if issubclass(w.category, ResourceWarning)] == []


def _arrays(path) -> dict:
    with np.load(path, allow_pickle=False) as data:
        return {name: data[name] for name in data.files}


def _corrupt(path, tmp_path, change) -> str:
    arrays = _arrays(path)
    change(arrays)
    target = tmp_path / "corrupt.npz"
    np.savez(target, **arrays)
    return str(target)


def _header(arrays, **changes) -> None:
    header = json.loads(str(arrays[HEADER]))
    header.update(changes)
    arrays[HEADER] = np.array(json.dumps(header))


def test_the_file_carries_kind_version_and_the_plants_identity(saved, pendulum):
    tracker, path = saved
    header = json.loads(str(_arrays(path)[HEADER]))
    assert header["kind"] == KIND and header["format_version"] == 1
    assert header["identity"] == pendulum.identity()
    loaded = TwoStageTracker.load(path)
    assert loaded.plant_identity == pendulum.identity() and loaded.saturate


@pytest.mark.parametrize("change, field, problem", [
    (lambda a: _header(a, format_version=99), "format_version", "version 99 is not supported"),
    (lambda a: _header(a, kind="controller"), "kind", "holds a 'controller'"),
    (lambda a: a.pop("K__coefficients"), "K__coefficients", "is missing"),
    (lambda a: a.update(x_f=np.array([np.nan, 0.0])), "x_f", "holds NaN or inf"),
    (lambda a: a.update(Q=np.eye(3)), "Q", r"has shape \(3, 3\), expected \(2, 2\)"),
    (lambda a: a.update(K_stage1=np.zeros((2, 2))), "K_stage1", "has shape"),
    (lambda a: a.update(t_f=np.float64(-1.0)), "t_f", "not after t0"),
    (lambda a: a.update(input_lower=np.array([np.nan])), "input_lower", "holds NaN"),
    (lambda a: a.update(input_upper=np.array([-9.0])), "input_upper", "below input_lower"),
    (lambda a: a.update(S__breaks=a["S__breaks"][::-1].copy()), "S__breaks",
     "strictly increasing"),
    (lambda a: a.update(x_ref__breaks=a["x_ref__breaks"] + 0.5), "x_ref__breaks",
     "not the tracker's"),
    (lambda a: a.update(u_ref__coefficients=a["u_ref__coefficients"][:5]),
     "u_ref__coefficients", "has shape"),
    (lambda a: a.update(k0__coefficients=np.full_like(a["k0__coefficients"], np.inf)),
     "k0__coefficients", "holds NaN or inf"),
    (lambda a: a.update(saturate=np.array("yes")), "saturate", "has dtype"),
])
def test_every_corrupted_field_is_named(saved, tmp_path, change, field, problem):
    _, path = saved
    corrupt = _corrupt(path, tmp_path, change)
    with pytest.raises(FileFormatError, match=problem) as info:
        TwoStageTracker.load(corrupt)
    assert info.value.path == corrupt and info.value.field == field


def test_truncated_text_and_headerless_files_name_the_file(saved, tmp_path):
    _, path = saved
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(path.read_bytes()[:1000])
    text = tmp_path / "notes.npz"
    text.write_text("not a tracker")
    headerless = tmp_path / "old.npz"
    np.savez(headerless, Q=np.eye(2))
    for bad, problem in ((truncated, "not a readable .npz"), (text, "not a readable .npz"),
                         (headerless, "no '__format__' header")):
        with pytest.raises(FileFormatError, match=problem) as info:
            TwoStageTracker.load(bad)
        assert info.value.path == str(bad)


@pytest.mark.parametrize("variant", hostile_files.VARIANTS)
def test_a_hostile_tracker_file_is_refused(saved, tmp_path, variant):
    path, field = hostile_files.variant(variant, saved[1], tmp_path, "x_f")
    hostile_files.assert_refused(TwoStageTracker.load, path, field)


def test_an_unused_member_of_a_tracker_file_is_never_read(saved, tmp_path):
    path = tmp_path / "padded.npz"
    path.write_bytes(saved[1].read_bytes())
    hostile_files.unused_member(path, 64 * 2**20)
    assert hostile_files.peak_bytes(TwoStageTracker.load, path) < 32 * 2**20
