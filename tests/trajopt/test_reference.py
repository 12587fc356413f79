"""Reference: save/load round trip and file checks, trajectories, validation, identity."""

import dataclasses
import json
import zipfile

import numpy as np
import pytest

from systems.errors import (
    DimensionError,
    FileFormatError,
    IdentityMismatchError,
    ParameterError,
    ParameterTypeError,
)
from systems.fileformat import HEADER, load_arrays, save_arrays
from systems.plants import Pendulum, PendulumParameters
from systems.trajopt import (
    CollocationOptions,
    MultipleShootingOptions,
    Reference,
    solve_trajectory,
)
from systems.trajopt.catalog import pendulum_swing_up
from systems.trajopt.reference import FILE_MEMBERS
from tests import hostile_files


@pytest.mark.parametrize("options", [CollocationOptions(), MultipleShootingOptions()])
def test_save_load_round_trip_is_exact(tmp_path, options):
    reference = solve_trajectory(pendulum_swing_up(num_segments=8, fixed_time=True), options)
    loaded = Reference.load(reference.save(tmp_path / "ref.npz"))
    for f in dataclasses.fields(Reference):
        a, b = getattr(reference, f.name), getattr(loaded, f.name)
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b)
        else:
            assert a == b or (np.isnan(a) and np.isnan(b)), f.name
    t = np.linspace(0, reference.t_f, 37)
    np.testing.assert_array_equal(loaded.x(t), reference.x(t))
    np.testing.assert_array_equal(loaded.u(t), reference.u(t))


def test_held_input_reference_has_one_sided_slopes():
    reference = solve_trajectory(pendulum_swing_up(num_segments=8, fixed_time=True),
                                 MultipleShootingOptions(substeps=2))
    assert reference.has_slope_jumps
    x = reference.state_trajectory()
    xdot = x.derivative(1)
    k = 2  # a segment boundary (2 substeps per segment)
    t = reference.times[k]
    np.testing.assert_allclose(xdot.value(t - 1e-9).ravel(), reference.left_state_derivatives[:, k],
                               atol=1e-5)
    np.testing.assert_allclose(xdot.value(t + 1e-9).ravel(), reference.state_derivatives[:, k],
                               atol=1e-5)
    np.testing.assert_allclose(x.value(t).ravel(), reference.states[:, k], atol=1e-12)


def test_bad_shapes_raise():
    with pytest.raises(DimensionError, match="left_state_derivatives"):
        Reference(times=np.array([0.0, 1.0]), states=np.zeros((2, 2)),
                  state_derivatives=np.zeros((2, 2)), inputs=np.zeros((1, 2)),
                  left_state_derivatives=np.zeros((3, 2)))


# -- files: kind, version, identity, every field checked ------------------------------------


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    reference = solve_trajectory(pendulum_swing_up(num_segments=8, fixed_time=True))
    path = reference.save(tmp_path_factory.mktemp("ref") / "ref.npz")
    return reference, path


def _rewrite(path, target, change):
    """Copy the file with ``change(arrays, header)`` applied."""
    stored = load_arrays(path, "reference", (1,), FILE_MEMBERS)
    arrays = dict(stored.arrays)
    header = {"kind": stored.kind, "format_version": stored.version,
              "identity": stored.identity}
    change(arrays, header)
    return save_arrays(target, header["kind"], header["format_version"], arrays,
                       header["identity"])


def test_file_records_kind_version_and_the_plant_identity(saved):
    reference, path = saved
    stored = load_arrays(path, "reference", (1,), FILE_MEMBERS)
    assert stored.kind == "reference" and stored.version == 1
    assert stored.identity == Pendulum().identity() == reference.plant_identity


@pytest.mark.parametrize("change, field", [
    (lambda a, h: h.update(format_version=99), "format_version"),
    (lambda a, h: h.update(kind="controller"), "kind"),
    (lambda a, h: a.pop("states"), "states"),
    (lambda a, h: a.update(times=a["times"][:-1]), "states"),
    (lambda a, h: a.update(inputs=np.full_like(a["inputs"], np.nan)), "inputs"),
    (lambda a, h: a.update(quality=np.array("bogus")), "quality"),
    (lambda a, h: a.update(input_interpolation=np.array("cubic")), "input_interpolation"),
    (lambda a, h: a.update(iterations=np.array(-7)), "iterations"),
    (lambda a, h: a.update(times=a["times"][::-1].copy()), "(fields together)"),
], ids=["version", "kind", "missing", "shape", "nan", "quality", "interpolation", "range",
        "order"])
def test_corrupted_files_raise_file_format_error_naming_file_and_field(saved, tmp_path,
                                                                       change, field):
    _, path = saved
    bad = _rewrite(path, tmp_path / "bad.npz", change)
    with pytest.raises(FileFormatError) as info:
        Reference.load(bad)
    assert info.value.field == field and info.value.path == str(bad)
    assert str(bad) in str(info.value)


def test_truncated_and_foreign_files(saved, tmp_path):
    _, path = saved
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(path.read_bytes()[:200])
    text = tmp_path / "notes.npz"
    text.write_text("not an archive")
    for bad in (truncated, text, tmp_path / "missing.npz"):
        with pytest.raises(FileFormatError, match=str(bad.name)):
            Reference.load(bad)
    old = tmp_path / "old.npz"  # written by np.savez before headers existed
    with zipfile.ZipFile(path) as z, zipfile.ZipFile(old, "w") as out:
        for name in z.namelist():
            if not name.startswith(HEADER):
                out.writestr(name, z.read(name))
    with pytest.raises(FileFormatError, match="header"):
        Reference.load(old)


def test_binding_to_another_plant_is_refused(saved):
    reference, path = saved
    heavy = Pendulum(PendulumParameters(mass=2.0))
    with pytest.raises(IdentityMismatchError, match="dynamics_sha256"):
        Reference.load(path, plant=heavy)
    with pytest.raises(IdentityMismatchError):
        reference.check_plant(heavy)
    assert Reference.load(path, plant=heavy, allow_identity_mismatch=True).cost == reference.cost
    Reference.load(path, plant=Pendulum()).check_plant(Pendulum())
    weak = Pendulum(input_limit=0.1)
    with pytest.raises(IdentityMismatchError, match="input_upper"):
        reference.check_plant(weak)


@pytest.mark.parametrize("values, error, match", [
    (dict(times=[0.0, np.nan]), ParameterError, "Reference.times"),
    (dict(states=np.array([[0.0, np.inf], [0.0, 0.0]])), ParameterError, "Reference.states"),
    (dict(cost="9"), ParameterTypeError, "Reference.cost"),
    (dict(iterations=2.5), ParameterTypeError, "Reference.iterations"),
    (dict(quality="great"), ParameterError, "Reference.quality"),
    (dict(method=3), ParameterTypeError, "Reference.method"),
    (dict(input_interpolation="quadratic"), DimensionError, "odd number of knots"),
])
def test_bad_fields_raise_naming_them(values, error, match):
    fields = dict(times=[0.0, 1.0], states=np.zeros((2, 2)), state_derivatives=np.zeros((2, 2)),
                  inputs=np.zeros((1, 2)))
    fields.update(values)
    with pytest.raises(error, match=match):
        Reference(**fields)


def test_sampling_times_are_checked():
    reference = Reference(times=[0.0, 1.0], states=np.zeros((2, 2)),
                          state_derivatives=np.zeros((2, 2)), inputs=np.zeros((1, 2)))
    with pytest.raises(ParameterError, match="Reference time t must be a finite"):
        reference.x(float("nan"))
    with pytest.raises(ParameterError, match="must not contain NaN"):
        reference.u([0.5, float("inf")])
    with pytest.raises(ParameterTypeError):
        reference.x("0.5")
    assert json.dumps(reference.plant_identity) == "{}"


@pytest.mark.parametrize("variant", hostile_files.VARIANTS)
def test_a_hostile_reference_file_is_refused(saved, tmp_path, variant):
    path, field = hostile_files.variant(variant, saved[1], tmp_path, "times")
    hostile_files.assert_refused(Reference.load, path, field)


def test_an_unused_member_of_a_reference_file_is_never_read(saved, tmp_path):
    path = tmp_path / "padded.npz"
    path.write_bytes(saved[1].read_bytes())
    hostile_files.unused_member(path, 64 * 2**20)
    assert hostile_files.peak_bytes(Reference.load, path) < 32 * 2**20


def test_a_reference_without_identity_is_not_saved(tmp_path):
    reference = Reference(times=[0.0, 1.0], states=np.zeros((2, 2)),
                          state_derivatives=np.zeros((2, 2)), inputs=np.zeros((1, 2)))
    with pytest.raises(ParameterError, match="empty identity"):
        reference.save(tmp_path / "hand_made.npz")
