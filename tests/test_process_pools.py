"""Worker processes kept between calls: reused, and never outliving the process that made them."""

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from systems import process_pools
from systems.process_pools import (
    LivePool,
    acquire,
    die_with_parent,
    give_back,
    idle_worker_pids,
    shutdown_process_pools,
    worker_context,
)

ROOT = Path(__file__).resolve().parents[1]

PARENT = textwrap.dedent("""
    import os, sys, time
    from systems.process_pools import LivePool, acquire, give_back, idle_worker_pids
    from systems.process_pools import die_with_parent, worker_context

    if __name__ == "__main__":
        key = ("test", "forkserver", 2)
        pool = acquire(key, lambda: LivePool(worker_context("forkserver"), 2, die_with_parent))
        assert sorted(pool.executor.map(abs, [-1, -2, -3])) == [1, 2, 3]
        give_back(key, pool)  # idle, kept for the next call
        server = [p for p in os.listdir("/proc") if p.isdigit() and "forkserver" in
                  open(f"/proc/{p}/cmdline").read() and open(f"/proc/{p}/stat").read().split()[3]
                  == str(os.getpid())]
        print(*idle_worker_pids(), *server, flush=True)
        time.sleep(120)
""")


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state not in ("Z", "X")


def _pool(workers: int = 2) -> LivePool:
    return LivePool(worker_context("forkserver"), workers, die_with_parent)


@pytest.mark.timeout(120)
def test_an_idle_pool_is_reused_then_stopped_after_its_idle_time(monkeypatch):
    shutdown_process_pools()
    key = ("test reuse", "forkserver", 2)
    pool = acquire(key, _pool)
    assert list(pool.executor.map(abs, [-1, -2])) == [1, 2]
    give_back(key, pool)
    kept = set(idle_worker_pids())
    assert len(kept) == 2 and acquire(key, _pool) is pool  # the same pool, the same workers
    monkeypatch.setattr(process_pools, "IDLE_S", 0.1)
    give_back(key, pool)
    deadline = time.monotonic() + 30
    while any(_alive(p) for p in kept) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not idle_worker_pids() and not any(_alive(p) for p in kept)


@pytest.mark.timeout(120)
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux's prctl")
def test_idle_workers_and_their_fork_server_die_with_a_sigkilled_parent():
    parent = subprocess.Popen([sys.executable, "-c", PARENT], cwd=ROOT, text=True,
                              stdout=subprocess.PIPE, env={**os.environ, "PYTHONPATH": str(ROOT)})
    pids = [int(p) for p in parent.stdout.readline().split()]
    assert len(pids) == 3 and all(_alive(p) for p in pids)  # two workers and the server
    parent.kill()
    parent.communicate(timeout=30)
    deadline = time.monotonic() + 10
    while any(_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    left = [p for p in pids if _alive(p)]
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    assert not left, "workers or their fork server outlived the SIGKILLed parent"
