"""The worker side of a Monte-Carlo batch on a Dask cluster: the task, its watchdog, its stop flag.

:func:`dask_chunk` is what the parent (dask_backend.py) submits: it runs
a range of samples on the worker's cached session and returns ChunkResults.
The factory, judge and options travel with every task as one blob pickled
once by the parent (so a restarted worker needs nothing from a lost one);
each worker thread unpickles it and builds the closed loop once per batch.

Around it, one watchdog thread per worker process does what the local pool's
parent does from outside (pool_backend.py):

- it kills its own worker process (SIGKILL) when a run has been going for
  ``run_wall_budget_s`` plus the pool's grace period, stuck inside one Drake
  integration step (``AdvanceTo`` releases the GIL, so this thread runs), or
  when its judge has been going as long (timed from the judge's start).
  Before that it leaves a marker on the scheduler, ``[batch, "killed",
  index] = [seconds, stage]`` (``Client.set_metadata``; stage "budget" for
  the run, "judge" for its judge); a rerun of the chunk skips the marked
  sample and records it as an error of that stage, as the pool does. Dask's
  nanny restarts the worker;
- it polls the scheduler for ``[batch, "stop"]`` (set by the parent on
  Ctrl-C) every STOP_POLL_S while a chunk runs, and the chunk then stops
  before its next run: Dask cannot interrupt a running task, so this is how
  an interrupted batch frees a cluster that this process does not own.
"""

from __future__ import annotations

import logging
import os
import signal
import threading
import time
from dataclasses import dataclass

from diagrams.monte_carlo.inputs import MonteCarloOptions, MonteCarloSamples
from diagrams.monte_carlo.pool_backend import POLL_S
from diagrams.monte_carlo.records import STAGE_BUDGET, STAGE_JUDGE, SampleError
from diagrams.monte_carlo.session import (
    ChunkResult,
    SimulationSession,
    describe,
    kill_after_s,
    overrun_error,
)
from systems.errors import ClosedLoopBuildError

_log = logging.getLogger(__name__)

KILLED = "killed"
STOP = "stop"
STOP_POLL_S = 0.5
"""How often a worker running a chunk asks the scheduler whether the batch was stopped."""


class _Batch(threading.local):
    """This worker thread's batch: its key, judge, options and session."""

    key: str | None = None


_batch = _Batch()


def _unpacked(payload: bytes, batch_key: str) -> _Batch:
    """The batch of ``batch_key`` in this thread, unpickled and built on first use."""
    if _batch.key == batch_key:
        return _batch
    from distributed.protocol.pickle import loads

    try:
        factory, judge, options = loads(payload)
    except Exception as error:  # e.g. a module the worker does not have
        raise ClosedLoopBuildError(
            f"a Dask worker could not unpickle the batch's factory, judge and options "
            f"({type(error).__name__}: {error}); the workers need the modules that define them "
            "(this package, and the caller's own), at the caller's versions") from None
    _batch.key = None  # a build that raises leaves no half-made batch
    _batch.session = SimulationSession(factory, options)
    _batch.judge, _batch.options, _batch.key = judge, options, batch_key
    _log.info("worker %d built the closed loop of %s for batch %s", os.getpid(),
              describe(factory), batch_key)
    return _batch


class BatchStopped(Exception):
    """The parent stopped the batch (Ctrl-C): the chunk ends before its next run."""


def budget_error(index: int, seed: int, marker: tuple[float, str],
                 options: MonteCarloOptions) -> SampleError:
    """The error of a sample whose worker the watchdog killed; ``marker`` is (seconds, stage)."""
    seconds, stage = marker
    return overrun_error(index, seed, stage, seconds, options, ": its Dask worker was killed")


def killed_markers(client, batch_key: str) -> dict[int, tuple[float, str]]:
    """The samples of ``batch_key`` the watchdogs killed: index -> (seconds, stage)."""
    markers = client.get_metadata([batch_key, KILLED], default=None) or {}
    return {int(index): (float(marker[0]), str(marker[1])) for index, marker in markers.items()}


@dataclass
class _Watched:
    """One chunk running in one thread, and its RunReporter: the sample it runs (-1 between
    runs), the stage a hang would be blamed on ("budget" while simulating, "judge" while
    judging) and since when (time.monotonic(), restarted when the judge starts)."""

    key: str
    kill_after: float
    index: int = -1
    since: float = 0.0
    stage: str = STAGE_BUDGET
    stop: bool = False

    def started(self, index: int) -> None:
        if self.stop:
            raise BatchStopped(f"batch {self.key} was stopped by its caller")
        self.since, self.stage = time.monotonic(), STAGE_BUDGET
        self.index = index

    def judging(self) -> None:
        self.since, self.stage = time.monotonic(), STAGE_JUDGE

    def finished(self) -> None:
        self.index = -1


class _Watchdog:
    """The daemon thread of one worker process; it watches every chunk running in it."""

    _instance: _Watchdog | None = None
    _create = threading.Lock()

    def __init__(self, client):
        self.client, self.pid = client, os.getpid()
        self.watched: dict[int, _Watched] = {}
        self.lock = threading.Lock()
        threading.Thread(target=self._loop, name="monte-carlo watchdog", daemon=True).start()

    @classmethod
    def of_this_process(cls, client) -> _Watchdog:
        with cls._create:
            if cls._instance is None or cls._instance.pid != os.getpid():
                cls._instance = cls(client)
            return cls._instance

    def watch(self, watched: _Watched) -> None:
        with self.lock:
            self.watched[threading.get_ident()] = watched

    def unwatch(self) -> None:
        with self.lock:
            self.watched.pop(threading.get_ident(), None)

    def _loop(self) -> None:
        polled = 0.0
        while True:
            time.sleep(POLL_S)
            now = time.monotonic()
            with self.lock:
                chunks = list(self.watched.values())
            for chunk in chunks:
                index, stage, since = chunk.index, chunk.stage, chunk.since
                if index >= 0 and now - since > chunk.kill_after and chunk.index == index \
                        and chunk.stage == stage:
                    self._kill(chunk.key, index, now - since, stage)
            if chunks and now - polled > STOP_POLL_S:
                polled = now
                self._poll_stop(chunks)

    def _poll_stop(self, chunks: list[_Watched]) -> None:
        for key in {chunk.key for chunk in chunks}:
            try:
                stopped = self.client.get_metadata([key, STOP], default=False)
            except Exception:  # the scheduler is away: keep running, the parent decides
                continue
            if stopped:
                for chunk in chunks:
                    chunk.stop = chunk.stop or chunk.key == key

    def _kill(self, key: str, index: int, seconds: float, stage: str) -> None:
        where = "in its judge" if stage == STAGE_JUDGE else "inside the simulator"
        _log.error("sample %d of batch %s ran %.1f s %s: killing this worker (pid %d)", index,
                   key, seconds, where, os.getpid())
        try:
            self.client.set_metadata([key, KILLED, str(index)], [float(seconds), stage])
        finally:
            os.kill(os.getpid(), signal.SIGKILL)


def dask_chunk(payload: bytes, samples: MonteCarloSamples, first_index: int,
               batch_key: str) -> tuple[ChunkResult, ...]:
    """Samples first_index.. of ``samples`` on this worker, skipping those the watchdog killed.

    ``payload`` is ``distributed.protocol.pickle.dumps((factory, judge,
    options))``. Returns the chunk as consecutive ChunkResults (a killed
    sample is its own one-sample result with a budget error, or a judge error if its judge
    hung). Raises
    ClosedLoopBuildError if the payload does not unpickle or the closed loop
    does not build here, BatchStopped if the batch was stopped.
    """
    from distributed import get_client

    client = get_client()
    killed = killed_markers(client, batch_key)
    batch = _unpacked(payload, batch_key)
    session, judge, options = batch.session, batch.judge, batch.options
    watchdog = _Watchdog.of_this_process(client)
    watched = _Watched(batch_key, kill_after_s(options))
    watchdog.watch(watched)
    results, cursor, stop = [], first_index, first_index + len(samples)
    try:
        for index in sorted(i for i in killed if first_index <= i < stop) + [stop]:
            if cursor < index:
                part = samples.take(cursor - first_index, index - first_index)
                results.append(session.run_chunk(judge, part, cursor, watched))
            if index < stop:
                seed = int(samples.seeds[index - first_index])
                results.append(ChunkResult.of_errors(
                    [budget_error(index, seed, killed[index], options)], samples.num_states,
                    len(judge.metric_names)))
            cursor = index + 1
    finally:
        watchdog.unwatch()
    return tuple(results)
