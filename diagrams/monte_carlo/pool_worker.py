"""The worker side of the supervised pool (pool_backend.py beside it): its slot and its task.

Each worker process claims one slot of a shared-memory array and writes into
it, around every run, (pid, sample index, time.monotonic() at the start of
the phase, phase); the phase is SIMULATING, then JUDGING with the clock
restarted when the judge starts, so that the parent's watchdog, which reads
the slots, blames a hang on the part that hangs. The index is -1 between runs
and -2 while the worker builds its closed loop. A worker ignores SIGINT (the
parent handles Ctrl-C and stops it) and asks the kernel to kill it if the
parent dies (Linux ``PR_SET_PDEATHSIG``).
"""

from __future__ import annotations

import os
import signal
import time

from diagrams.monte_carlo.batch import Batch
from diagrams.monte_carlo.session import ChunkResult, SimulationSession
from systems.parent_death import arm_parent_death_signal

IDLE, BUILDING = -1.0, -2.0
SIMULATING, JUDGING = 0.0, 1.0
FIELDS = 4  # pid, sample index (or IDLE / BUILDING), time.monotonic() at phase start, phase


class _Worker:
    batch: Batch | None = None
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


def init_worker(batch: Batch, slots, counter) -> None:
    """The pool's initializer: claim a slot, ignore SIGINT, die with the parent. It never
    builds (a build that raised here would only kill the worker without a word)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and stops us
    arm_parent_death_signal()
    with counter.get_lock():
        slot = counter.value
        counter.value += 1
    slots[FIELDS * slot] = float(os.getpid())
    slots[FIELDS * slot + 1] = IDLE
    _Worker.batch, _Worker.session, _Worker.slots, _Worker.slot = batch, batch.session, slots, slot


def pool_task(start: int, stop: int) -> ChunkResult:
    """Samples start..stop-1 of the batch, on this worker's session (built on first use
    unless inherited from the parent)."""
    batch, slots, base = _Worker.batch, _Worker.slots, FIELDS * _Worker.slot
    if _Worker.session is None:
        slots[base + 2], slots[base + 1] = time.monotonic(), BUILDING
        _Worker.session = SimulationSession(batch.factory, batch.options)
        slots[base + 1] = IDLE
    return _Worker.session.run_chunk(batch.judge, batch.samples.take(start, stop), start,
                                     _SlotReporter(slots, _Worker.slot))
