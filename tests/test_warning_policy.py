"""The suite's warning policy (pyproject.toml filterwarnings, tests/conftest.py): a warning raised
from the project's own code fails its test, a fork of a multi-threaded process fails the run."""

import os
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("module", ["systems.fileformat", "diagrams.monte_carlo.pool_backend",
                                    "studies.harness.cli", "systems"])
@pytest.mark.parametrize("category", [DeprecationWarning, PendingDeprecationWarning,
                                      FutureWarning])
def test_a_deprecation_from_the_project_is_an_error(module, category):
    with pytest.raises(category):
        warnings.warn_explicit("deprecated", category, f"{module}.py", 1, module=module)


@pytest.mark.parametrize("module", ["numpy.lib", "systemsfoo", "pydrake.systems"])
def test_a_deprecation_from_elsewhere_is_only_reported(module):
    with warnings.catch_warnings(record=True) as caught:
        warnings.warn_explicit("deprecated", DeprecationWarning, "x.py", 1, module=module)
    assert len(caught) == 1


def test_a_resource_warning_is_an_error_anywhere():
    with pytest.raises(ResourceWarning):
        warnings.warn_explicit("unclosed file", ResourceWarning, "x.py", 1, module="numpy.lib")


FORKING_TEST = '''
import os
import threading


def test_forks_while_another_thread_runs():
    stop = threading.Event()
    thread = threading.Thread(target=stop.wait)
    thread.start()
    pid = os.fork()
    if pid == 0:
        os._exit(0)
    os.waitpid(pid, 0)
    stop.set()
    thread.join()
'''


def test_a_fork_of_a_multi_threaded_process_fails_the_run_though_its_test_passed(tmp_path):
    test = tmp_path / "test_forking.py"
    test.write_text(FORKING_TEST)
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-p", "tests.conftest",
         "-c", str(ROOT / "pyproject.toml"), "--rootdir", str(ROOT), str(test)],
        cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True, text=True,
        timeout=120)
    assert "1 passed" in done.stdout, done.stdout + done.stderr
    assert "fork of a multi-threaded process" in done.stdout
    assert "::test_forks_while_another_thread_runs: " in done.stdout  # the test, where it forked
    assert "test_forking.py:10" in done.stdout
    assert done.returncode == pytest.ExitCode.TESTS_FAILED, done.stdout
