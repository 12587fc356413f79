"""Hygiene shared by every test module.

A fork of a multi-threaded process fails the suite. Python's DeprecationWarning for it cannot be
made an error (CPython drops the exception os.fork would raise), so pyproject.toml records it
"always", every such warning is noted here, listed after the tests, and the session exits with
status 1 (TESTS_FAILED) although every test passed. A test that forks such a process on
purpose says so with
``@pytest.mark.filterwarnings("ignore:This process .* is multi-threaded:DeprecationWarning")``.
"""

import os
import re
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import pytest

THREADED_FORK = re.compile(r"This process \(pid=\d+\) is multi-threaded, use of fork\(\)")
_threaded_forks: list[str] = []


def pytest_warning_recorded(warning_message, when, nodeid, location):
    if THREADED_FORK.search(str(warning_message.message)):
        _threaded_forks.append(f"{nodeid or when}: {warning_message.filename}:"
                               f"{warning_message.lineno}")


def pytest_sessionfinish(session, exitstatus):
    if _threaded_forks and exitstatus == pytest.ExitCode.OK:
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    if _threaded_forks:
        terminalreporter.section("fork of a multi-threaded process", red=True)
        for line in _threaded_forks:
            terminalreporter.line(line)
        terminalreporter.line(f"forks of a multi-threaded process: {len(_threaded_forks)}; the "
                              "run fails (a child forked so can deadlock): start workers with "
                              "forkserver or spawn (tests/conftest.py)")


@pytest.fixture(autouse=True, scope="module")
def _no_dask_thread_after_the_module():
    """A Dask LocalCluster's scheduler runs in the process that starts it and leaves Dask's idle
    "offload" thread behind: every later test that forks a worker pool would then warn that
    the process is multi-threaded. After a module that used Dask (its clusters are closed by
    then: this fixture is torn down last), give Dask a fresh offload executor, which starts
    its thread only when used. (A private attribute of distributed: if it goes, this does
    nothing, and a later test that forks on purpose, under "fork", fails the session.)"""
    yield
    utils = sys.modules.get("distributed.utils")
    old = getattr(utils, "_offload_executor", None)
    if not isinstance(old, ThreadPoolExecutor) or not getattr(old, "_threads", None):
        return
    utils._offload_executor = ThreadPoolExecutor(max_workers=1,
                                                 thread_name_prefix="Dask-Offload")
    old.shutdown(wait=True)
    deadline = time.monotonic() + THREAD_EXIT_S  # joined threads take a moment to leave the OS
    while _os_threads() > threading.active_count() and time.monotonic() < deadline:
        time.sleep(0.01)


THREAD_EXIT_S = 2.0


def _os_threads() -> int:
    try:
        return len(os.listdir("/proc/self/task"))
    except OSError:  # not Linux
        return 0
