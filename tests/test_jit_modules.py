"""The generated-module loader: one file per text in the kernel directory, loaded once."""

import os
import sys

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


def test_an_unwritable_directory_falls_back_to_the_temporary_one(tmp_path, monkeypatch):
    if os.geteuid() == 0:
        blocked = tmp_path / "a_file"
        blocked.write_text("not a directory")
        monkeypatch.setenv("DGC_KERNEL_DIR", str(blocked / "kernels"))
    else:
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        monkeypatch.setenv("DGC_KERNEL_DIR", str(locked / "kernels"))
    directory = jit_modules.kernel_directory()
    assert directory.name.startswith("drake-guaranteed-control-kernels-")
    assert os.access(directory, os.W_OK)
