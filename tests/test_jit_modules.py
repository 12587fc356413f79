"""The generated-module loader: one file per text in a private kernel directory, loaded once;
a directory another user could write is refused and the module compiled in memory.
(The attack itself, numba's pickles planted in such a directory: test_jit_cache_attack.py.)"""

import logging
import os
import stat
import sys
import tempfile

import numpy as np
import pytest

from systems import jit_modules


@pytest.fixture
def kernel_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("DGC_KERNEL_DIR", str(tmp_path / "kernels"))
    return tmp_path / "kernels"


def test_a_module_is_written_once_named_by_its_text_and_loaded_once(kernel_dir):
    source = f"VALUE = 41 + 1  # {kernel_dir}\n"
    key = jit_modules.text_key(source)
    module = jit_modules.load_module("test_module", key, source)
    assert module.VALUE == 42
    path = kernel_dir / f"test_module_{key}.py"
    assert path.read_text() == source
    assert sys.modules[f"test_module_{key}"] is module
    stamp = path.stat().st_mtime_ns
    assert jit_modules.load_module("test_module", key, source) is module
    assert path.stat().st_mtime_ns == stamp
    assert [p.name for p in kernel_dir.iterdir()] == [path.name]  # no temporary left


def test_different_texts_have_different_keys():
    assert jit_modules.text_key("a = 1\n") != jit_modules.text_key("a = 2\n")
    assert len(jit_modules.text_key("a = 1\n")) == 20


def test_a_stale_file_under_the_key_is_replaced(kernel_dir):
    source = f"VALUE = 'fresh'  # {kernel_dir}\n"
    key = jit_modules.text_key(source)
    kernel_dir.mkdir(parents=True)
    (kernel_dir / f"stale_module_{key}.py").write_text("VALUE = 'stale'\n")
    assert jit_modules.load_module("stale_module", key, source).VALUE == "fresh"


NOBODY = 65534
"""uid of ``nobody`` (Debian, this machine): the other user of the ownership cases."""

as_root = pytest.mark.skipif(os.geteuid() != 0, reason="giving a file to another user needs root")


@pytest.fixture
def temporary(tmp_path, monkeypatch):
    """A private temporary directory for the fallback, instead of the machine's /tmp."""
    path = tmp_path / "tmp"
    path.mkdir(mode=0o700)
    monkeypatch.setattr(tempfile, "tempdir", str(path))
    return path


def _unwritable(tmp_path) -> str:
    """A path that cannot be created, even by root: a file stands where a directory must."""
    blocked = tmp_path / "a_file"
    blocked.write_text("not a directory")
    return str(blocked / "kernels")


def _mode(path) -> int:
    return stat.S_IMODE(os.lstat(path).st_mode)


def test_every_level_the_toolkit_creates_is_private(tmp_path, monkeypatch):
    monkeypatch.delenv("DGC_KERNEL_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    directory = jit_modules.kernel_directory()
    assert directory == tmp_path / "cache" / "drake-guaranteed-control" / "kernels"
    for level in (tmp_path / "cache", directory.parent, directory):
        assert _mode(level) == 0o700


def test_an_unwritable_directory_falls_back_to_a_private_temporary_one(
        tmp_path, monkeypatch, temporary):
    monkeypatch.setenv("DGC_KERNEL_DIR", _unwritable(tmp_path))
    directory = jit_modules.kernel_directory()
    assert directory == temporary / f"drake-guaranteed-control-kernels-{os.getuid()}"
    assert _mode(directory) == 0o700
    assert jit_modules.kernel_directory() == directory  # and it passes its own check again


def _refused(caplog, *words):
    messages = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert any(all(word in m for word in words) for m in messages), messages


@pytest.mark.parametrize("mode", [0o777, 0o755, 0o750])
def test_a_fallback_others_can_enter_is_refused(tmp_path, monkeypatch, temporary, caplog,
                                                mode):
    monkeypatch.setenv("DGC_KERNEL_DIR", _unwritable(tmp_path))
    fallback = temporary / f"drake-guaranteed-control-kernels-{os.getuid()}"
    fallback.mkdir()
    fallback.chmod(mode)
    assert jit_modules.kernel_directory() is None
    _refused(caplog, str(fallback), f"mode {mode:o}", "in memory")
    assert _mode(fallback) == mode  # refused, never repaired behind the user's back


@as_root
def test_a_fallback_of_another_user_is_refused(tmp_path, monkeypatch, temporary, caplog):
    monkeypatch.setenv("DGC_KERNEL_DIR", _unwritable(tmp_path))
    fallback = temporary / f"drake-guaranteed-control-kernels-{os.getuid()}"
    fallback.mkdir(mode=0o700)
    os.chown(fallback, NOBODY, NOBODY)
    assert jit_modules.kernel_directory() is None
    _refused(caplog, str(fallback), "another user", f"uid {NOBODY}")


def test_a_fallback_that_is_a_link_is_refused(tmp_path, monkeypatch, temporary, caplog):
    monkeypatch.setenv("DGC_KERNEL_DIR", _unwritable(tmp_path))
    target = tmp_path / "elsewhere"
    target.mkdir(mode=0o700)
    fallback = temporary / f"drake-guaranteed-control-kernels-{os.getuid()}"
    fallback.symlink_to(target)
    assert jit_modules.kernel_directory() is None
    _refused(caplog, str(fallback), "symbolic link")


def test_a_world_writable_kernel_dir_is_refused_naming_the_variable(kernel_dir, caplog):
    kernel_dir.mkdir(mode=0o777)
    kernel_dir.chmod(0o777)
    if os.geteuid() == 0:
        os.chown(kernel_dir, NOBODY, NOBODY)
    assert jit_modules.kernel_directory() is None
    _refused(caplog, "DGC_KERNEL_DIR", str(kernel_dir), "mkdir -m 700")


def test_a_kernel_dir_readable_by_others_is_accepted(kernel_dir):
    kernel_dir.mkdir(mode=0o755)
    kernel_dir.chmod(0o755)  # what earlier versions created: nobody else can write there
    assert jit_modules.kernel_directory() == kernel_dir


def test_a_directory_above_that_others_can_write_is_refused(tmp_path, monkeypatch, caplog):
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)  # not sticky: anyone may rename the kernel directory and put another
    monkeypatch.setenv("DGC_KERNEL_DIR", str(shared / "kernels"))
    assert jit_modules.kernel_directory() is None
    _refused(caplog, str(shared), "above it is writable")
    shared.chmod(0o1777)  # sticky, like /tmp: only the owner may rename what is in it
    assert jit_modules.kernel_directory() == shared / "kernels"


def test_a_shared_pycache_is_refused(kernel_dir, caplog):
    kernel_dir.mkdir(mode=0o700)
    (kernel_dir / "__pycache__").mkdir(mode=0o777)
    (kernel_dir / "__pycache__").chmod(0o777)
    assert jit_modules.kernel_directory() is None
    _refused(caplog, "__pycache__", "writable by other users")


@pytest.mark.parametrize("how", ["link", "writable", pytest.param("foreign", marks=as_root)])
def test_a_module_file_not_ours_is_never_imported(kernel_dir, tmp_path, caplog, how):
    source = f"VALUE = 'ours'  # {kernel_dir} {how}\n"
    key = jit_modules.text_key(source)
    kernel_dir.mkdir(mode=0o700)
    path = kernel_dir / f"planted_{key}.py"
    planted = tmp_path / "planted.py" if how == "link" else path
    planted.write_text("VALUE = 'planted'\n")
    if how == "link":
        path.symlink_to(planted)
    elif how == "writable":
        path.chmod(0o666)
    else:
        os.chown(path, NOBODY, NOBODY)
    module = jit_modules.load_module("planted", key, source)
    assert module.VALUE == "ours"
    assert getattr(module, "__file__", None) is None  # compiled in memory
    assert planted.read_text() == "VALUE = 'planted'\n"  # and nothing written through a link
    _refused(caplog, str(path))


def test_a_refused_module_is_compiled_in_memory_without_numba_cache(kernel_dir):
    kernel_dir.mkdir(mode=0o777)
    kernel_dir.chmod(0o777)
    source = ("import numpy as np\nfrom numba import njit\n\n\n"
              "@njit(cache=True, inline='always')\ndef square(x):\n    return x * x\n\n\n"
              f"@njit(cache=True, error_model='numpy')  # {kernel_dir}\n"
              "def total(x):\n    s = 0.0\n    for v in x:\n        s += square(v)\n"
              "    return s\n")
    module = jit_modules.load_module("in_memory", jit_modules.text_key(source), source)
    assert module.total(np.arange(4.0)) == 14.0
    assert module.total.stats.cache_path is None and module.square.stats.cache_path is None
    assert list(kernel_dir.iterdir()) == []


def test_without_cache_turns_off_every_decorators_cache_only():
    text = jit_modules.without_cache(
        "@njit(cache=True, inline='always')\ndef f(x):\n    return dict(cache=True)\n")
    assert "cache=False" in text and "inline='always'" in text
    assert "dict(cache=True)" in text


def test_without_any_creatable_directory_modules_are_compiled_in_memory(
        tmp_path, monkeypatch, caplog):
    monkeypatch.setenv("DGC_KERNEL_DIR", _unwritable(tmp_path))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "a_file"))  # a file, not a directory
    assert jit_modules.kernel_directory() is None
    _refused(caplog, "no kernel cache", "can be created", "DGC_KERNEL_DIR")
    source = f"VALUE = 'in memory'  # {tmp_path}\n"
    module = jit_modules.load_module("nowhere", jit_modules.text_key(source), source)
    assert module.VALUE == "in memory" and getattr(module, "__file__", None) is None
