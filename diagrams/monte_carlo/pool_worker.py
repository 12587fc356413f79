"""The worker side of the supervised pool (pool_backend.py beside it): its slot and its task.

Each worker process claims one slot of a shared-memory array and writes into
it, around every run, (pid, sample index, time.monotonic() at the start of
the phase, phase); the phase is SIMULATING, then JUDGING with the clock
restarted when the judge starts, so that the parent's watchdog, which reads
the slots, blames a hang on the part that hangs. The index is -1 between runs
and -2 while the worker builds its closed loop. A worker ignores SIGINT (the
parent handles Ctrl-C and stops it) and asks the kernel to kill it if the
parent dies (Linux ``PR_SET_PDEATHSIG``).

A worker outlives its batch (systems/process_pools.py): each task names its batch by a
token and carries it pickled; the worker unpickles and builds it only when the
token is new to it, and then holds that batch alone. Under "fork" the batch is
the initializer's, inherited with the parent's built session.
"""

from __future__ import annotations

import os
import pickle
import signal
import time

from diagrams.monte_carlo.batch import Batch
from diagrams.monte_carlo.session import ChunkResult, SimulationSession
from systems.errors import ClosedLoopBuildError
from systems.parent_death import arm_parent_death_signal, release_fork_server

IDLE, BUILDING = -1.0, -2.0
SIMULATING, JUDGING = 0.0, 1.0
FIELDS = 4  # pid, sample index (or IDLE / BUILDING), time.monotonic() at phase start, phase


class _Worker:
    batch: Batch | None = None
    token: str | None = None
    session: SimulationSession | None = None
    slots = None
    slot: int = -1


class _SlotReporter:
    """Writes the running sample into this worker's slot (start time and phase before index;
    the judge's start time before its phase)."""

    def __init__(self, slots, slot: int):
        self.slots, self.base = slots, FIELDS * slot

    def started(self, index: int) -> None:
        self.slots[self.base + 2] = time.monotonic()
        self.slots[self.base + 3] = SIMULATING
        self.slots[self.base + 1] = float(index)

    def judging(self) -> None:
        self.slots[self.base + 2] = time.monotonic()
        self.slots[self.base + 3] = JUDGING

    def finished(self) -> None:
        self.slots[self.base + 1] = IDLE


def init_worker(slots, counter, batch: Batch | None = None) -> None:
    """The pool's initializer: claim a slot, ignore SIGINT, die with the parent. It never
    builds (a build that raised here would only kill the worker without a word). ``batch``:
    under "fork" only, the batch every task runs (with the parent's session)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and stops us
    release_fork_server()  # else this worker would keep the server, its parent, alive
    arm_parent_death_signal()
    with counter.get_lock():
        slot = counter.value
        counter.value += 1
    slots[FIELDS * slot] = float(os.getpid())
    slots[FIELDS * slot + 1] = IDLE
    _Worker.slots, _Worker.slot = slots, slot
    if batch is not None:
        _Worker.batch, _Worker.session = batch, batch.session


def pool_task(token: str | None, payload: bytes | None, start: int, stop: int) -> ChunkResult:
    """Samples start..stop-1 of the batch ``token`` (``payload``: that batch pickled; both None
    under "fork"), on this worker's session of it (built on first use unless inherited)."""
    slots, base = _Worker.slots, FIELDS * _Worker.slot
    if token is not None and token != _Worker.token:
        _Worker.batch = _Worker.session = None  # free the previous batch before this one
        _Worker.batch, _Worker.token = _unpickle(payload), token
    batch = _Worker.batch
    if _Worker.session is None:
        slots[base + 2], slots[base + 1] = time.monotonic(), BUILDING
        _Worker.session = SimulationSession(batch.factory, batch.options)
        slots[base + 1] = IDLE
    return _Worker.session.run_chunk(batch.judge, batch.samples.take(start, stop), start,
                                     _SlotReporter(slots, _Worker.slot))


def _unpickle(payload: bytes) -> Batch:
    try:
        return pickle.loads(payload)
    except Exception as error:
        raise ClosedLoopBuildError(
            f"a Monte-Carlo worker process could not unpickle the batch ({type(error).__name__}: "
            f"{error}): define the factory and judge in a module the workers can import (a "
            "notebook's or a script's unguarded classes are not)") from None
