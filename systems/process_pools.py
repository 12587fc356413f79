"""Worker processes kept between calls: started once, reused, stopped when idle.

Starting a worker under "forkserver" or "spawn" costs far more than most
pieces of work sent to it: the process imports the caller's main module again
and loads the compiled kernels. A study runs dozens of Monte-Carlo batches and
several multi-start solves, so a :class:`LivePool` (a ``ProcessPoolExecutor``
and what its owner keeps with it, e.g. the workers' shared-memory slots) is
kept between calls under a key (its user, start method and worker count).

Lifetime: :func:`acquire` hands out the idle pool of a key (or makes one);
:func:`give_back` keeps a healthy pool for the next call and stops it after
``IDLE_S`` seconds unused; a pool whose work broke it, or was interrupted, is
stopped at once by its user and never given back. :func:`shutdown_process_pools`
stops every idle pool (also at exit, and before a "fork" pool: a fork must not
copy an idle pool's threads).

:func:`worker_context` is the multiprocessing context of a start method; under
"forkserver" the fork server (one per process, started by the first pool that
needs it) imports every module registered with :func:`preload` before it
forks, so that a worker starts with Drake and the toolkit already imported.
"""

from __future__ import annotations

import atexit
import multiprocessing
import threading
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor

from systems.parent_death import arm_parent_death_signal, release_fork_server

IDLE_S = 60.0
"""Seconds an idle pool's workers wait for the next call before they are stopped."""

_PRELOAD: set[str] = set()


class LivePool:
    """One process pool, and ``state``: what its owner keeps with it (e.g. workers' slots)."""

    def __init__(self, context, workers: int, initializer: Callable | None = None,
                 initargs: tuple = (), state=None):
        self.workers, self.state = workers, state
        self.executor = ProcessPoolExecutor(workers, mp_context=context, initializer=initializer,
                                            initargs=initargs)
        self.timer: threading.Timer | None = None

    @property
    def broken(self) -> bool:
        return bool(getattr(self.executor, "_broken", False))

    def processes(self) -> list:
        return list((getattr(self.executor, "_processes", None) or {}).values())

    def shutdown(self) -> None:
        self.executor.shutdown(wait=True, cancel_futures=True)


_IDLE: dict[tuple, LivePool] = {}
_LOCK = threading.Lock()


def die_with_parent() -> None:
    """A worker's initializer: it dies with the process that started the pool (also when that
    one is SIGKILLed: the parent-death signal, and under "forkserver" the server's pipe
    released, systems/parent_death.py)."""
    release_fork_server()
    arm_parent_death_signal()


def preload(modules) -> None:
    """Modules the fork server imports when it starts (a server already running keeps its own)."""
    _PRELOAD.update(modules)


def worker_context(method: str):
    """The multiprocessing context of start ``method``; under "forkserver" the server imports
    the :func:`preload` modules when it starts."""
    context = multiprocessing.get_context(method)
    if method == "forkserver":
        context.set_forkserver_preload(sorted(_PRELOAD))
    return context


def acquire(key: tuple, make: Callable[[], LivePool]) -> LivePool:
    """The idle pool of ``key``, or ``make()``; the caller owns it until :func:`give_back`
    (or stops it itself)."""
    with _LOCK:
        pool = _IDLE.pop(key, None)
        if pool is not None and pool.timer is not None:
            pool.timer.cancel()
    if pool is not None and not pool.broken:
        return pool
    if pool is not None:
        pool.shutdown()
    return make()


def give_back(key: tuple, pool: LivePool) -> None:
    """Keep a healthy pool for the next call under ``key``; stop it after IDLE_S seconds."""
    if pool.broken:
        pool.shutdown()
        return
    with _LOCK:
        previous = _IDLE.pop(key, None)
        _IDLE[key] = pool
        pool.timer = threading.Timer(IDLE_S, _expire, (key, pool))
        pool.timer.daemon = True
        pool.timer.start()
    if previous is not None:
        _stop(previous)


def shutdown_process_pools() -> None:
    """Stop every idle pool's workers now (the next call starts new ones)."""
    with _LOCK:
        pools = list(_IDLE.values())
        _IDLE.clear()
    for pool in pools:
        _stop(pool)


def idle_worker_pids() -> list[int]:
    """The process ids of every idle pool's workers (for tests and diagnostics)."""
    with _LOCK:
        return [p.pid for pool in _IDLE.values() for p in pool.processes()]


def _expire(key: tuple, pool: LivePool) -> None:
    with _LOCK:
        if _IDLE.get(key) is not pool:
            return  # taken again meanwhile
        del _IDLE[key]
    pool.shutdown()


def _stop(pool: LivePool) -> None:
    if pool.timer is not None:
        pool.timer.cancel()
    pool.shutdown()


atexit.register(shutdown_process_pools)
