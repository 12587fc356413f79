"""Chunks of a Monte-Carlo batch on a Dask cluster, supervised: no hang, no lost sample, Ctrl-C.

``run_monte_carlo(..., executor=DaskExecutor)`` (systems/executors.py) comes
here; the worker side is dask_worker.py. Which of the local pool's guarantees
(pool_backend.py) hold on Dask, and how:

- **a run stuck inside Drake** is killed: the worker's own watchdog thread
  marks the sample on the scheduler and SIGKILLs its worker process after the
  pool's budget + grace; the sample becomes an error with stage "budget" (a
  judge that hangs as long: stage "judge") and
  the rest of its chunk is rerun (Dask's nanny restarts the worker). A worker
  started without a nanny (``dask worker --no-nanny``) is not restarted.
- **a dead worker** (killed, out of memory, its machine gone): Dask reruns
  its task up to ``distributed.scheduler.allowed-failures`` times (0 in a
  LocalCluster started by ``open_executor``, 3 by Dask's default), then
  reports ``KilledWorker``; the runner then retries each sample of that chunk
  alone (the parent cannot see which sample a remote worker was running), one
  at a time with nothing else in flight (a worker's death takes the tasks
  queued on it too), and a sample whose worker dies again is an error with
  stage "worker". After
  MAX_CRASHED_SAMPLES such samples the rest are errors instead of retries.
- **no hang without workers**: if the cluster has had no worker for
  ``DaskExecutor.worker_wait_s``, the samples not yet run become errors; a
  chunk the scheduler cancels (the client lost it) is an error record.
- **errors recorded per sample**, the simulator's and the judge's, as
  everywhere (session.py); a factory whose build()
  raises on a worker raises ClosedLoopBuildError here.
- **Ctrl-C** cancels the chunks not started and sets the batch's stop flag:
  running chunks stop before their next run (within STOP_POLL_S plus one
  run), a stuck run at its budget. Dask cannot interrupt a running task; a
  LocalCluster started by ``open_executor`` is closed on the way out, which
  kills its worker processes at once.

``distributed`` is optional: this module imports it only inside
:func:`run_on_dask`, so importing the runner never needs it.
"""

from __future__ import annotations

import logging
import time
import uuid
from collections import deque
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, CancelledError, Future, wait

from diagrams.monte_carlo.batch import Batch, check_picklable
from diagrams.monte_carlo.dask_worker import STOP, budget_error, dask_chunk, killed_markers
from diagrams.monte_carlo.pool_backend import MAX_CRASHED_SAMPLES, POLL_S
from diagrams.monte_carlo.records import STAGE_WORKER, SampleError
from diagrams.monte_carlo.session import ChunkResult
from systems.errors import ClosedLoopBuildError
from systems.executors import DaskExecutor

_log = logging.getLogger(__name__)

WORKER_CHECK_S = 1.0
"""How often the parent asks the scheduler how many workers it has."""


class _DaskBatch:
    """One batch's chunks on a cluster: submitted, collected, retried, stopped."""

    def __init__(self, executor: DaskExecutor, batch: Batch,
                 on_chunk: Callable[[ChunkResult], None], dumps: Callable[[object], bytes]):
        self.executor, self.batch, self.on_chunk = executor, batch, on_chunk
        self.key = f"monte-carlo-{uuid.uuid4().hex}"
        # pickled once here, unpickled once per worker thread: not once per task
        self.payload = dumps((batch.factory, batch.judge, batch.options))
        self.futures: dict[Future, tuple[int, int, bool]] = {}  # -> (start, stop, alone)
        self.alone: deque[int] = deque()  # samples to retry alone, one at a time
        self.crashed: list[int] = []

    def run(self, ranges: list[tuple[int, int]]) -> None:
        stopped = False
        try:
            for start, stop in ranges:
                self._submit(start, stop, alone=False)
            self._supervise()
        except BaseException:  # Ctrl-C or a fatal error: nothing more of this batch runs
            stopped = True
            self._stop()
            raise
        finally:
            if not stopped:
                self._forget()

    def _submit(self, start: int, stop: int, alone: bool) -> None:
        future = self.executor.submit(dask_chunk, self.payload,
                                      self.batch.samples.take(start, stop), start, self.key)
        self.futures[future] = (start, stop, alone)

    def _supervise(self) -> None:
        checked, workerless_since = 0.0, None
        while self.futures or self.alone:
            if not self.futures:  # alone with nothing else in flight: a death is its own
                index = self.alone.popleft()
                self._submit(index, index + 1, alone=True)
            done, _ = wait(list(self.futures), timeout=POLL_S, return_when=FIRST_COMPLETED)
            for future in done:
                self._collect(future, *self.futures.pop(future))
            now = time.monotonic()
            if self.futures and now - checked >= WORKER_CHECK_S:
                checked = now
                if self._workers() > 0:
                    workerless_since = None
                    continue
                workerless_since = workerless_since or now
                if now - workerless_since > self.executor.worker_wait_s:
                    self._give_up(f"the Dask cluster had no worker for "
                                  f"{self.executor.worker_wait_s:g} s (worker_wait_s)")

    def _workers(self) -> int:
        try:
            return self.executor.worker_count()
        except Exception:  # the scheduler does not answer: as good as no worker
            return 0

    def _collect(self, future: Future, start: int, stop: int, alone: bool) -> None:
        try:
            chunks = future.result()
        except ClosedLoopBuildError:
            raise
        except CancelledError:
            self._errors(start, stop, "Cancelled", "the Dask scheduler cancelled the chunk (the "
                         "client lost the scheduler, or the task was released)")
            return
        except Exception as error:
            if type(error).__name__ == "KilledWorker":
                self._lost(start, stop, alone)
            else:
                self._errors(start, stop, type(error).__name__, f"the chunk of samples "
                             f"{start}..{stop - 1} raised on a Dask worker: {error}")
            return
        for chunk in chunks:
            self.on_chunk(chunk)

    def _lost(self, start: int, stop: int, alone: bool) -> None:
        """A chunk whose worker died (KilledWorker): its killed samples are budget errors, the
        rest is rerun (split around them), or each retried alone if nothing explains it."""
        killed = self._killed()
        explained = [i for i in range(start, stop) if i in killed]
        for index in explained:
            seed = int(self.batch.samples.seeds[index])
            self._deliver([budget_error(index, seed, killed[index], self.batch.options)])
        if explained:
            cursor = start
            for index in explained + [stop]:
                if cursor < index:
                    self._submit(cursor, index, alone=False)
                cursor = index + 1
        elif alone:
            self.crashed.append(start)
            self._errors(start, stop, "WorkerDied", "its Dask worker died while running it, "
                         "also when retried alone; not retried again")
            if len(self.crashed) >= MAX_CRASHED_SAMPLES:
                self._give_up(f"Dask workers died on samples {self.crashed} even when retried "
                              "alone")
        else:
            _log.warning("a Dask worker died running samples %d..%d; retrying each alone",
                         start, stop - 1)
            self.alone.extend(range(start, stop))

    def _killed(self) -> dict[int, tuple[float, str]]:
        return killed_markers(self.executor.client, self.key)

    def _give_up(self, why: str) -> None:
        _log.error("Monte-Carlo on Dask: %s; the remaining samples are recorded as errors", why)
        for future, (start, stop, _) in list(self.futures.items()):
            future.cancel()
            self._errors(start, stop, "NotRun", f"not run: {why}")
        for index in self.alone:
            self._errors(index, index + 1, "NotRun", f"not run: {why}")
        self.futures.clear()
        self.alone.clear()

    def _errors(self, start: int, stop: int, kind: str, message: str) -> None:
        seeds = self.batch.samples.seeds
        self._deliver([SampleError(i, int(seeds[i]), STAGE_WORKER, kind, message)
                       for i in range(start, stop)])

    def _deliver(self, errors: list[SampleError]) -> None:
        self.on_chunk(ChunkResult.of_errors(errors, self.batch.samples.num_states,
                                            self.batch.num_metrics))

    def _stop(self) -> None:
        for future in self.futures:
            future.cancel()
        try:  # kept on the scheduler (a few bytes): workers still running a chunk read it
            self.executor.client.set_metadata([self.key, STOP], True)
        except Exception as error:
            _log.warning("could not tell the Dask workers to stop batch %s: %s", self.key, error)

    def _forget(self) -> None:
        try:
            self.executor.client.set_metadata(self.key, None)
        except Exception:  # the batch is over; a leftover marker harms no one
            pass


def run_on_dask(executor: DaskExecutor, batch: Batch, ranges: list[tuple[int, int]],
                on_chunk: Callable[[ChunkResult], None]) -> None:
    """Run every range on the cluster; every sample ends in ``on_chunk``.

    Raises ParameterError first if the factory or judge does not pickle with Dask's pickler.
    """
    from distributed.protocol.pickle import dumps  # optional dependency; pickle, else cloudpickle

    check_picklable(batch.factory, batch.judge, "a Dask cluster", dumps,
                    "use classes and functions that the workers can import")
    _DaskBatch(executor, batch, on_chunk, dumps).run(ranges)
