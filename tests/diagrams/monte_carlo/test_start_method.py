"""The worker pool's start method: no fork of a multi-threaded process unless asked for.

Python warns (DeprecationWarning) on every fork of a process that runs more than one thread;
CPython drops that warning when it is turned into an error, so these tests record warnings
("always") and look for it.
"""

from __future__ import annotations

import importlib.util
import os
import signal
import subprocess
import sys
import threading
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from diagrams.monte_carlo import MonteCarloOptions, run_monte_carlo
from diagrams.monte_carlo.pool_backend import PRELOAD
from diagrams.monte_carlo.records import SUCCESS
from tests.diagrams.monte_carlo.fault_loops import StableLoop
from tests.diagrams.monte_carlo.fault_loops import options as _options
from tests.diagrams.monte_carlo.fault_loops import samples as _samples
from tests.diagrams.monte_carlo.fault_loops import tracking_judge as _judge

HANG_GUARD_S = 120
ROOT = Path(__file__).resolve().parents[3]
THREADED_FORK = "is multi-threaded, use of fork()"


def _threaded_forks(run) -> tuple[object, list[str]]:
    """Call ``run()`` while another thread of this process runs; (its value, the fork
    warnings it raised)."""
    stop = threading.Event()
    thread = threading.Thread(target=stop.wait, name="busy elsewhere")
    thread.start()
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            value = run()
    finally:
        stop.set()
        thread.join()
    return value, [str(w.message) for w in caught if THREADED_FORK in str(w.message)]


def test_the_default_start_method_is_not_fork():
    assert MonteCarloOptions().start_method == "forkserver"


@pytest.mark.timeout(HANG_GUARD_S)
def test_the_default_pool_never_forks_this_multi_threaded_process():
    result, forks = _threaded_forks(
        lambda: run_monte_carlo(StableLoop(), _judge(), _samples(6), _options()))
    assert forks == []
    assert result.backend == "process pool (forkserver)"
    assert result.num_errors == 0 and all(result.verdicts == SUCCESS)


@pytest.mark.timeout(HANG_GUARD_S)
def test_fork_stays_an_explicit_choice_and_is_what_python_warns_about():
    """The check above can fail: the same batch under "fork" forks this threaded process."""
    result, forks = _threaded_forks(
        lambda: run_monte_carlo(StableLoop(), _judge(), _samples(6),
                                _options(start_method="fork")))
    assert forks and result.num_errors == 0


def test_every_preloaded_module_exists():
    """The fork server skips a module that does not import: a typo would only cost speed."""
    assert all(importlib.util.find_spec(name) is not None for name in PRELOAD)


NO_FORK_SCRIPT = '''
import threading
from tests.diagrams.monte_carlo.fault_loops import StableLoop, options, samples, tracking_judge
from diagrams.monte_carlo import run_monte_carlo

if __name__ == "__main__":
    threading.Thread(target=threading.Event().wait, daemon=True).start()
    for _ in range(2):  # a second pool forks from the same server
        result = run_monte_carlo(StableLoop(), tracking_judge(), samples(4), options())
        assert result.num_errors == 0, result.errors
    print("ran", result.backend, flush=True)
'''


def _run_script(tmp_path, text: str) -> subprocess.CompletedProcess:
    """``text`` as a script, with every DeprecationWarning shown (-W is passed on to the fork
    server and to spawned workers)."""
    script = tmp_path / "script.py"
    script.write_text(text)
    return subprocess.run([sys.executable, "-W", "always::DeprecationWarning", str(script)],
                          cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)},
                          capture_output=True, text=True, timeout=HANG_GUARD_S / 2)


@pytest.mark.timeout(HANG_GUARD_S)
def test_neither_the_caller_nor_the_fork_server_forks_a_threaded_process(tmp_path):
    done = _run_script(tmp_path, NO_FORK_SCRIPT)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ran process pool (forkserver)"
    assert "multi-threaded" not in done.stderr


UNGUARDED_SCRIPT = '''
from tests.diagrams.monte_carlo.fault_loops import StableLoop, options, samples, tracking_judge
from diagrams.monte_carlo import run_monte_carlo
from systems.errors import ExecutorStartError

try:  # no `if __name__ == "__main__":`: every worker runs this again while it starts
    run_monte_carlo(StableLoop(), tracking_judge(), samples(4), options())
except ExecutorStartError as error:
    print("refused:", error, flush=True)
    raise SystemExit(4)
'''


@pytest.mark.timeout(HANG_GUARD_S)
def test_a_script_without_a_main_guard_is_refused_with_the_fix(tmp_path):
    done = _run_script(tmp_path, UNGUARDED_SCRIPT)
    assert done.returncode == 4, done.stdout + done.stderr
    assert "died while starting" in done.stdout
    assert 'guard its top-level code with `if __name__ == "__main__":`' in done.stdout
    assert "not run" not in done.stdout  # refused at once, not three pools of dying workers



@dataclass(frozen=True)
class _SlowBuildButTheFirst:
    """Every worker builds its own loop (forkserver); all but the first to build take
    ``seconds`` longer (a marker file in ``markers``)."""

    markers: str
    seconds: float

    def build(self):
        try:
            (Path(self.markers) / "first-build").touch(exist_ok=False)
        except FileExistsError:
            (Path(self.markers) / "slow-build").touch()
            time.sleep(self.seconds)
        return StableLoop().build()


@dataclass(frozen=True)
class _KillsOnTheFirstRun:
    """SIGKILLs the worker that judges the batch's first run (once over all workers), as soon
    as another worker is in its slow build."""

    markers: str

    @property
    def metric_names(self):
        return _judge().metric_names

    def __call__(self, record):
        marker = Path(self.markers) / "killed"
        if not marker.exists():
            deadline = time.monotonic() + HANG_GUARD_S / 4
            while not (Path(self.markers) / "slow-build").exists() and \
                    time.monotonic() < deadline:
                time.sleep(0.01)
            marker.write_text(str(record.index))
            os.kill(os.getpid(), signal.SIGKILL)
        return _judge()(record)


@pytest.mark.timeout(HANG_GUARD_S)
def test_a_worker_still_building_when_another_dies_is_no_build_failure(tmp_path):
    """Under forkserver each worker builds its loop: when one worker dies, the executor stops
    the others, maybe in the middle of their build; that is no ClosedLoopBuildError."""
    samples = _samples(6)
    clean = run_monte_carlo(StableLoop(), _judge(), samples, _options())
    result = run_monte_carlo(_SlowBuildButTheFirst(str(tmp_path), 2.0),
                             _KillsOnTheFirstRun(str(tmp_path)), samples, _options(chunk_size=1))
    assert (tmp_path / "killed").exists() and (tmp_path / "slow-build").exists()
    assert result.num_errors == 0
    np.testing.assert_array_equal(result.final_states, clean.final_states)
