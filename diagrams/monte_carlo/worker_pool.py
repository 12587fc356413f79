"""Worker processes kept between Monte-Carlo batches: started once, reused, stopped when idle.

Starting a worker under "forkserver" or "spawn" costs far more than most
batches' runs: the process imports the caller's main module again, loads the
compiled kernels and builds its closed loop. A study runs dozens of batches,
so :class:`LivePool` keeps a ``ProcessPoolExecutor`` and the workers'
shared-memory slots (pool_worker.py) between batches of one start method and
worker count. Each task then carries its batch, pickled once in the parent,
with a token; a worker unpickles it and builds the session only when the token
is new to it, and keeps one batch at a time (the previous one's memory is
freed when the next arrives).

Lifetime: :func:`acquire` hands out the idle pool of that key (or starts one);
:func:`give_back` keeps a healthy pool for the next batch and stops it after
``IDLE_S`` seconds without work; a pool whose batch broke it, or was
interrupted, is stopped at once by its user (pool_backend.py) and never given
back. :func:`shutdown_worker_pools` stops every idle pool (also at exit, and
before a "fork" pool: a fork must not copy the idle pool's threads).
"""

from __future__ import annotations

import atexit
import threading
from concurrent.futures import ProcessPoolExecutor

from diagrams.monte_carlo.pool_worker import FIELDS, IDLE, init_worker

IDLE_S = 60.0
"""Seconds an idle pool's workers wait for the next batch before they are stopped."""


class LivePool:
    """One process pool and its workers' slots (pid, sample, phase start, phase per worker)."""

    def __init__(self, context, workers: int, batch=None):
        self.workers = workers
        self.slots = context.Array("d", FIELDS * workers, lock=False)
        for k in range(workers):
            self.slots[FIELDS * k], self.slots[FIELDS * k + 1] = -1.0, IDLE
        counter = context.Value("i", 0)
        self.executor = ProcessPoolExecutor(workers, mp_context=context, initializer=init_worker,
                                            initargs=(self.slots, counter, batch))
        self.timer: threading.Timer | None = None

    @property
    def broken(self) -> bool:
        return bool(getattr(self.executor, "_broken", False))

    def processes(self) -> list:
        return list((getattr(self.executor, "_processes", None) or {}).values())

    def shutdown(self) -> None:
        self.executor.shutdown(wait=True, cancel_futures=True)


_IDLE: dict[tuple[str, int], LivePool] = {}
_LOCK = threading.Lock()


def acquire(context, method: str, workers: int) -> LivePool:
    """The idle pool of (method, workers), or a new one; the caller owns it until
    :func:`give_back` (or stops it itself)."""
    with _LOCK:
        pool = _IDLE.pop((method, workers), None)
        if pool is not None and pool.timer is not None:
            pool.timer.cancel()
    if pool is not None and not pool.broken:
        return pool
    if pool is not None:
        pool.shutdown()
    return LivePool(context, workers)


def give_back(pool: LivePool, method: str) -> None:
    """Keep a healthy pool for the next batch; stop it after IDLE_S seconds unused."""
    if pool.broken:
        pool.shutdown()
        return
    key = (method, pool.workers)
    with _LOCK:
        previous = _IDLE.pop(key, None)
        _IDLE[key] = pool
        pool.timer = threading.Timer(IDLE_S, _expire, (key, pool))
        pool.timer.daemon = True
        pool.timer.start()
    if previous is not None:
        _stop(previous)


def shutdown_worker_pools() -> None:
    """Stop every idle pool's workers now (they are started again by the next batch)."""
    with _LOCK:
        pools = list(_IDLE.values())
        _IDLE.clear()
    for pool in pools:
        _stop(pool)


def idle_worker_pids() -> list[int]:
    """The process ids of every idle pool's workers (for tests and diagnostics)."""
    with _LOCK:
        return [p.pid for pool in _IDLE.values() for p in pool.processes()]


def _expire(key, pool: LivePool) -> None:
    with _LOCK:
        if _IDLE.get(key) is not pool:
            return  # taken again meanwhile
        del _IDLE[key]
    pool.shutdown()


def _stop(pool: LivePool) -> None:
    if pool.timer is not None:
        pool.timer.cancel()
    pool.shutdown()


atexit.register(shutdown_worker_pools)
