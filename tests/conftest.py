"""Hygiene shared by every test module."""

import os
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import pytest


@pytest.fixture(autouse=True, scope="module")
def _no_dask_thread_after_the_module():
    """A Dask LocalCluster's scheduler runs in the process that starts it and leaves Dask's idle
    "offload" thread behind: every later test that forks a worker pool would then warn that
    the process is multi-threaded. After a module that used Dask (its clusters are closed by
    then: this fixture is torn down last), give Dask a fresh offload executor, which starts
    its thread only when used. (A private attribute of distributed: if it goes, this does
    nothing and the warnings come back; nothing fails.)"""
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
