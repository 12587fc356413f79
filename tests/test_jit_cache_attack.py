"""The attack on the kernel cache, played: another user prepares the kernel directory (world-
writable, theirs, or a link to theirs) with numba's index files replaced by a pickle that
creates a marker file when unpickled. The next process that compiles the kernel must refuse the
directory, never create the marker, and still compute the right result; a private cache is
reused across processes as before. In this process: both real kernels, compiled in memory
when their directory is refused, compute what their numpy forms compute.

Each process here is a fresh Python (as the next solve would be) running ``_PROBE``: it loads
a small kernel through :func:`systems.jit_modules.load_module` and prints what it got. The
planted files are first shown to work: the plain import that the loader used to do runs the
pickle (the control), so a marker that stays absent means the loader refused it.
"""

import json
import os
import pickle
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from systems import jit_modules
from systems.abcd.kernels.compiled_field import CompiledField
from systems.abcd.successor import rk4_flow
from systems.plants import Pendulum
from systems.trajopt.dynamics import DynamicsDerivatives

pytestmark = pytest.mark.slow  # every test runs fresh interpreters that compile kernels

ROOT = Path(__file__).resolve().parents[1]
NOBODY = 65534
"""uid of ``nobody`` (Debian, this machine): the other user."""

as_root = pytest.mark.skipif(os.geteuid() != 0, reason="giving a file to another user needs root")

KERNEL = '''import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def square(x):
    return x * x


@njit(cache=True, error_model="numpy")
def total(x):
    s = 0.0
    for v in x:
        s += square(v)
    return s
'''
"""The kernel every process compiles: sum of squares (of 0, 1, 2, 3: 14)."""

NAME = "attack_probe"

_PROBE = '''
import json, logging, sys
logging.basicConfig(level=logging.WARNING, stream=sys.stderr)
import numpy as np
from systems import jit_modules
source = open(sys.argv[1]).read()
module = jit_modules.load_module("attack_probe", jit_modules.text_key(source), source)
value = module.total(np.arange(4.0))
print(json.dumps({"value": value, "file": getattr(module, "__file__", None),
                  "hits": sum(module.total.stats.cache_hits.values()),
                  "misses": sum(module.total.stats.cache_misses.values())}))
'''

_CONTROL = '''
import importlib.util, sys
import numpy as np
spec = importlib.util.spec_from_file_location(sys.argv[2], sys.argv[1])
module = importlib.util.module_from_spec(spec)
sys.modules[sys.argv[2]] = module
spec.loader.exec_module(module)
print(module.total(np.arange(4.0)))
'''
"""What the loader used to do with a directory that it found: import the file from it."""


class _Marker:
    """Unpickled, it creates the file ``path`` (what a planted pickle could do: anything)."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def _environment(tmp_path, **variables) -> dict:
    env = {k: v for k, v in os.environ.items()
           if k not in ("DGC_KERNEL_DIR", "NUMBA_CACHE_DIR", "XDG_CACHE_HOME", "TMPDIR")}
    env["PYTHONPATH"] = str(ROOT)
    blocked = tmp_path / "a_file"  # neither DGC_KERNEL_DIR nor the cache home can be created
    blocked.write_text("not a directory")
    env["XDG_CACHE_HOME"] = str(blocked / "cache")
    env.update({k: str(v) for k, v in variables.items()})
    return env


def _run(script, env, *args) -> subprocess.CompletedProcess:
    result = subprocess.run([sys.executable, "-c", script, *map(str, args)], env=env, cwd=ROOT,
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    return result


def _probe(env, tmp_path) -> tuple[dict, str]:
    source = tmp_path / "kernel_source.py"
    source.write_text(KERNEL)
    result = _run(_PROBE, env, source)
    return json.loads(result.stdout.strip().splitlines()[-1]), result.stderr


@pytest.fixture(scope="module")
def compiled(tmp_path_factory) -> Path:
    """A kernel directory as numba leaves it after a first solve (module file, __pycache__)."""
    tmp_path = tmp_path_factory.mktemp("legit")
    directory = tmp_path / "kernels"
    report, _ = _probe(_environment(tmp_path, DGC_KERNEL_DIR=directory), tmp_path)
    assert report["value"] == 14.0 and report["misses"] == 1
    assert any(p.suffix == ".nbi" for p in (directory / "__pycache__").iterdir())
    return directory


def _plant(compiled: Path, directory: Path, marker: Path, owner: int | None = None) -> None:
    """Copy the compiled kernel directory to ``directory``, world-writable, every numba index
    replaced by the marker pickle, everything given to ``owner`` if given."""
    shutil.copytree(compiled, directory)
    for index in (directory / "__pycache__").glob("*.nbi"):
        index.write_bytes(pickle.dumps(_Marker(marker)))
    for path in [directory, *directory.rglob("*")]:
        path.chmod(0o777 if path.is_dir() else 0o666)
        if owner is not None:
            os.chown(path, owner, owner)


def _listing(directory: Path) -> dict:
    return {str(p): (p.stat().st_mtime_ns, p.stat().st_size) for p in directory.rglob("*")}


def test_the_planted_files_run_their_pickle_when_imported_as_before(compiled, tmp_path):
    """The control: the planted directory is a live attack on a loader that trusts it."""
    planted, marker = tmp_path / "planted", tmp_path / "marker"
    _plant(compiled, planted, marker)
    module_file = next(planted.glob(f"{NAME}_*.py"))
    _run(_CONTROL, _environment(tmp_path), module_file, module_file.stem)
    assert marker.exists()


def _attack(compiled, tmp_path, *, where: str, owner: int | None = None, link: bool = False):
    """Plant the kernel directory the next process will use; run it; return what it said."""
    marker = tmp_path / "marker"
    temporary = tmp_path / "tmp"
    temporary.mkdir(mode=0o700)
    env = _environment(tmp_path, TMPDIR=temporary)
    if where == "fallback":
        target = temporary / f"drake-guaranteed-control-kernels-{os.getuid()}"
    else:
        target = tmp_path / "given"
        env["DGC_KERNEL_DIR"] = str(target)
    planted = tmp_path / "theirs" if link else target
    _plant(compiled, planted, marker, owner)
    if link:
        target.symlink_to(planted)
        planted.chmod(0o700)  # even a private-looking directory is not followed through a link
    before = _listing(planted)
    report, log = _probe(env, tmp_path)
    assert not marker.exists(), "the planted pickle ran"
    assert report["value"] == 14.0
    assert report["file"] is None and report["hits"] == 0  # compiled in memory, nothing loaded
    assert _listing(planted) == before  # nothing written into the planted directory either
    assert "refused" in log and str(target) in log
    return log


@as_root
def test_a_fallback_made_in_advance_by_another_user_is_refused(compiled, tmp_path):
    log = _attack(compiled, tmp_path, where="fallback", owner=NOBODY)
    assert f"uid {NOBODY}" in log


def test_a_world_writable_fallback_of_ours_is_refused(compiled, tmp_path):
    log = _attack(compiled, tmp_path, where="fallback")
    assert "mode 777" in log


def test_a_fallback_that_links_elsewhere_is_refused(compiled, tmp_path):
    log = _attack(compiled, tmp_path, where="fallback", link=True)
    assert "symbolic link" in log


@pytest.mark.parametrize("owner", [pytest.param(NOBODY, marks=as_root, id="theirs"),
                                   pytest.param(None, id="ours")])
def test_a_world_writable_kernel_dir_is_refused_naming_the_variable(compiled, tmp_path, owner):
    log = _attack(compiled, tmp_path, where="given", owner=owner)
    assert "DGC_KERNEL_DIR" in log and "mkdir -m 700" in log


def test_a_kernel_dir_that_links_elsewhere_is_refused(compiled, tmp_path):
    log = _attack(compiled, tmp_path, where="given", link=True)
    assert "symbolic link" in log


def test_a_private_cache_is_created_private_and_reused_by_the_next_process(tmp_path):
    temporary = tmp_path / "tmp"
    temporary.mkdir(mode=0o700)
    env = _environment(tmp_path, TMPDIR=temporary)  # the fallback: the cache home is blocked
    first, log = _probe(env, tmp_path)
    directory = temporary / f"drake-guaranteed-control-kernels-{os.getuid()}"
    assert first["value"] == 14.0 and first["misses"] == 1 and first["hits"] == 0
    assert first["file"] == str(next(directory.glob(f"{NAME}_*.py")))
    assert os.stat(directory).st_mode & 0o777 == 0o700
    assert "refused" not in log
    second, log = _probe(env, tmp_path)
    assert second["value"] == 14.0 and second["hits"] == 1 and second["misses"] == 0
    assert "refused" not in log


@pytest.fixture
def refused(tmp_path, monkeypatch):
    """This process's kernel directory refused (world-writable), no module loaded before."""
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)
    monkeypatch.setenv("DGC_KERNEL_DIR", str(shared))
    monkeypatch.setattr(jit_modules, "_MODULES", {})
    return shared


@pytest.mark.slow
def test_the_trajectory_dynamics_compiled_in_memory_are_the_numpy_ones(refused):
    plant = Pendulum()
    rng = np.random.default_rng(1)
    X, U = rng.normal(size=(plant.n, 9)), rng.normal(size=(plant.m, 9))
    compiled = DynamicsDerivatives(plant, "compiled")
    assert getattr(compiled.compiled.module, "__file__", None) is None
    for a, b in zip(compiled(X, U), DynamicsDerivatives(plant, "generated")(X, U), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-13)
    assert list(refused.iterdir()) == []


@pytest.mark.slow
def test_the_abstraction_kernel_compiled_in_memory_is_the_numpy_one(refused):
    plant = Pendulum()
    field = CompiledField(plant)
    assert getattr(field.module, "__file__", None) is None
    rng = np.random.default_rng(3)
    points = rng.uniform(-2.0, 2.0, size=(500, plant.n))
    inputs, which = np.array([[-1.0], [0.5]]), rng.integers(0, 2, size=500)
    np.testing.assert_array_equal(field.successors(points, which, inputs, 0.3, 5),
                                  rk4_flow(plant.f_batch, points, inputs[which], 0.3, 5))
    assert list(refused.iterdir()) == []
