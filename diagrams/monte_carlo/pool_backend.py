"""Chunks of runs on supervised worker processes: no hang, no lost sample, prompt Ctrl-C.

(The worker side, its shared-memory slot and its task, is pool_worker.py.)

The runner's default backend, a ``concurrent.futures.ProcessPoolExecutor``
(a dead worker surfaces as ``BrokenProcessPool``, never as a hang), plus
what the executor alone does not give:

- **a watchdog.** Each worker writes (pid, sample index, run start) into a
  shared-memory slot around every run. The parent polls the slots and
  SIGKILLs a worker whose run has exceeded ``run_wall_budget_s`` plus a grace
  period (the run's own monitor stops a run that returns to Python; this
  catches a run stuck inside one Drake integration step, which ignores
  SIGINT). That sample becomes an error with stage "budget"; a judge that
  hangs as long (timed from its own start) is killed the same way and its
  sample becomes an error with stage "judge".
- **retry of lost work.** When the pool breaks, finished chunks are kept; the
  samples that were running in a worker that died are *suspects*; every
  other unfinished sample goes to a fresh pool. Each suspect is retried once,
  alone in a one-worker pool; if its worker dies again it becomes an error
  with stage "worker" naming the exit code (e.g. -9: SIGKILL, the
  out-of-memory killer). After ``MAX_CRASHED_SAMPLES`` such samples, or
  ``MAX_UNEXPLAINED_BREAKS`` deaths outside any run, the remaining samples
  become errors instead of being retried for ever.
- **Ctrl-C.** Workers ignore SIGINT (a terminal sends it to the whole process
  group); the parent, interrupted, SIGKILLs them and re-raises, so nothing
  is left running. Workers also ask the kernel to kill them if the parent
  dies (Linux ``PR_SET_PDEATHSIG``).

No worker is forked from this process (unless ``start_method`` "fork" is chosen
explicitly): it may run Drake, numba, BLAS or Dask threads, and a fork of a
multi-threaded process can deadlock the child. Under the default "forkserver"
the workers are forked from multiprocessing's fork server, a process started
fresh (fork + exec) that runs nothing but forks; it imports PRELOAD once when
it starts, so a worker starts with Drake and its own code already imported.

Under "forkserver" and "spawn" the workers outlive the batch (systems/process_pools.py):
the next batch of the same worker count reuses them, and they stop after a
minute without work, at exit, or when a batch breaks or is interrupted. The
batch is pickled once and sent with each chunk; a worker builds its closed loop
once per batch. Under "fork" every batch gets fresh workers that inherit the
parent's already built session (nothing pickles).
"""

from __future__ import annotations

import logging
import os
import signal
import time
import uuid
from collections import deque
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field

from diagrams.monte_carlo.batch import Batch, check_picklable, dumps_for_workers
from diagrams.monte_carlo.pool_worker import BUILDING, FIELDS, IDLE, JUDGING, init_worker, pool_task
from diagrams.monte_carlo.records import STAGE_BUDGET, STAGE_JUDGE, STAGE_WORKER, SampleError
from diagrams.monte_carlo.session import ChunkResult, describe, kill_after_s, overrun_error
from systems.errors import ClosedLoopBuildError, ExecutorStartError
from systems.process_pools import (
    LivePool,
    acquire,
    give_back,
    preload,
    shutdown_process_pools,
    worker_context,
)

_log = logging.getLogger(__name__)

POLL_S = 0.05
"""How often the parent looks at the workers' slots while waiting for results."""

REAP_S = 2.0
"""After a break, how long the executor gets to stop the other workers before SIGKILL."""

THREAD_EXIT_S = 0.2
"""How long a finished pool's threads get to exit before the next pool forks."""

PRELOAD = ("diagrams.monte_carlo.pool_worker", "diagrams.closed_loop", "diagrams.tracking_judge")
"""What the fork server imports when it starts (multiprocessing's forkserver preload): the
worker's code with Drake and numpy, and the closed loops and judge the toolkit ships (a module
that fails to import is skipped). The caller's main module is imported by each worker."""
preload(PRELOAD)

MAX_CRASHED_SAMPLES = 3
MAX_UNEXPLAINED_BREAKS = 3

# -- in the parent ----------------------------------------------------------------------


@dataclass
class _PoolOutcome:
    broken: bool = False
    lost: list[tuple[int, int]] = field(default_factory=list)
    died: dict[int, str] = field(default_factory=dict)  # sample -> how its worker died
    killed: dict[int, float] = field(default_factory=dict)  # sample -> seconds when killed
    killed_judging: set[int] = field(default_factory=set)  # killed while its judge ran
    building: bool = False  # a worker died while building the closed loop
    started: bool = True  # some worker reached the initializer (claimed its slot)
    exit_codes: tuple = ()  # of the pool's workers, once it broke
    dead_since: float | None = None  # a worker has died but the executor has not noticed


class SupervisedPool:
    """Runs index ranges of one batch on worker processes (see the module docstring)."""

    def __init__(self, batch: Batch, workers: int, on_chunk: Callable[[ChunkResult], None]):
        self.batch, self.workers, self.on_chunk = batch, workers, on_chunk
        self.context = worker_context(batch.options.start_method)
        self.kill_after = kill_after_s(batch.options)
        self.token, self.payload = uuid.uuid4().hex, None
        if batch.options.start_method != "fork":  # pickled once, sent with every task
            self.payload = _payload(batch)

    def run(self, ranges: list[tuple[int, int]]) -> None:
        """Run every range; every sample ends in on_chunk, as a result or an error record."""
        queue, suspects = deque(ranges), deque()
        crashed, unexplained = [], 0
        while queue or suspects:
            if len(crashed) >= MAX_CRASHED_SAMPLES or unexplained >= MAX_UNEXPLAINED_BREAKS:
                self._give_up(queue, suspects, crashed, unexplained)
                return
            if suspects:  # a retry, alone in its own pool
                index = suspects.popleft()
                outcome = self._run_pool([(index, index + 1)], 1)
                if outcome.broken:
                    self._record_broken(outcome)
                    if index not in outcome.killed:
                        crashed.append(index)
                        how = outcome.died.get(index, "its worker process died")
                        self._error(index, STAGE_WORKER, "WorkerDied",
                                    f"{how}, also when retried alone; not retried again")
                continue
            batch_ranges = list(queue)
            queue.clear()
            outcome = self._run_pool(batch_ranges, min(self.workers, len(batch_ranges)))
            if outcome.broken:
                self._record_broken(outcome)
                explained = self._requeue(outcome, queue, suspects)
                unexplained += 0 if explained else 1

    def _record_broken(self, outcome: _PoolOutcome) -> None:
        """Raise if the workers died starting or building the closed loop; record the samples
        the watchdog killed."""
        method = self.batch.options.start_method
        if not outcome.started and method != "fork":
            raise ExecutorStartError(
                f"the Monte-Carlo worker processes (start_method {method!r}) died while starting, "
                f"before running anything ({', '.join(map(_exit, outcome.exit_codes))}; their "
                "own error is on stderr). Each worker imports the main script again: guard its "
                "top-level code with `if __name__ == \"__main__\":`, and define the factory and "
                "judge in an importable module (a notebook's classes are not)")
        if outcome.building:
            raise ClosedLoopBuildError(f"a worker process died while building the closed loop "
                                       f"of {describe(self.batch.factory)}")
        for index, seconds in outcome.killed.items():
            stage = STAGE_JUDGE if index in outcome.killed_judging else STAGE_BUDGET
            self._deliver(overrun_error(index, int(self.batch.samples.seeds[index]), stage,
                                        seconds, self.batch.options, ": its worker was killed"))

    def _requeue(self, outcome: _PoolOutcome, queue: deque, suspects: deque) -> bool:
        """Split the lost ranges around suspects and killed samples; False if nothing explains
        the break (a worker died outside any run)."""
        for start, stop in outcome.lost:
            cut = start
            for index in range(start, stop):
                if index in outcome.died or index in outcome.killed:
                    if cut < index:
                        queue.append((cut, index))
                    if index in outcome.died:
                        suspects.append(index)
                    cut = index + 1
            if cut < stop:
                queue.append((cut, stop))
        if outcome.died:
            _log.warning("a worker process died running samples %s; retrying each alone",
                         sorted(outcome.died))
        return bool(outcome.died or outcome.killed)

    def _give_up(self, queue, suspects, crashed, unexplained) -> None:
        why = (f"worker processes died on samples {crashed} even when retried alone"
               if len(crashed) >= MAX_CRASHED_SAMPLES else
               f"worker processes died {unexplained} times outside any run")
        _log.error("Monte-Carlo: %s; the remaining samples are recorded as errors", why)
        for start, stop in list(queue) + [(i, i + 1) for i in suspects]:
            for index in range(start, stop):
                self._error(index, STAGE_WORKER, "NotRun", f"not run: {why}")

    def _error(self, index: int, stage: str, kind: str, message: str) -> None:
        seed = int(self.batch.samples.seeds[index])
        self._deliver(SampleError(index, seed, stage, kind, message))

    def _deliver(self, error: SampleError) -> None:
        self.on_chunk(ChunkResult.of_errors([error], self.batch.samples.num_states,
                                            self.batch.num_metrics))

    # -- one pool ---------------------------------------------------------------

    def _run_pool(self, ranges: list[tuple[int, int]], workers: int) -> _PoolOutcome:
        method = self.batch.options.start_method
        threads = _os_threads()
        if method == "fork":  # a fresh pool inherits this batch and its built session
            shutdown_process_pools()  # a fork must not copy an idle pool's threads
            pool, task = _new_pool(self.context, workers, self.batch), (None, None)
        else:  # the workers of earlier batches, given this one by token
            pool = acquire(("monte carlo", method, workers),
                           lambda: _new_pool(self.context, workers))
            task = (self.token, self.payload)
        futures, outcome = {}, _PoolOutcome()
        try:
            for start, stop in ranges:
                futures[pool.executor.submit(pool_task, *task, start, stop)] = (start, stop)
            processes = pool.processes()
            self._supervise(futures, pool.state, workers, processes, outcome)
        except BaseException:  # Ctrl-C or a fatal error: stop every worker now
            _release(pool.executor, pool.processes())
            raise
        if outcome.broken:
            self._diagnose(pool.executor, processes, pool.state, workers, outcome)
            outcome.lost = [r for f, r in futures.items() if not _succeeded(f)]
            _release(pool.executor, processes)
        elif method == "fork" or workers != self.workers:
            pool.shutdown()  # a retry's one-worker pool is not kept
        else:
            give_back(("monte carlo", method, workers), pool)
        _let_threads_exit(threads)
        return outcome

    def _supervise(self, futures: dict, slots, workers: int, processes: list,
                   outcome: _PoolOutcome) -> None:
        pending = set(futures)
        while pending and not outcome.broken:
            done, pending = wait(pending, timeout=POLL_S, return_when=FIRST_COMPLETED)
            for future in done:
                self._collect(future, futures[future], outcome)
            if not outcome.broken:
                self._watch(slots, workers, outcome)
                _notice_dead_workers(processes, outcome)
        for future in pending:  # finished while the pool broke: keep their results
            if _succeeded(future):
                self.on_chunk(future.result())

    def _collect(self, future, chunk: tuple[int, int], outcome: _PoolOutcome) -> None:
        try:
            result = future.result()
        except BrokenProcessPool:
            outcome.broken = True
            return
        except ClosedLoopBuildError:
            raise
        except Exception as error:  # the chunk itself raised: its samples are errors
            start, stop = chunk
            message = f"the chunk of samples {start}..{stop - 1} raised: {error}"
            for index in range(start, stop):
                self._error(index, STAGE_WORKER, type(error).__name__, message)
            return
        self.on_chunk(result)

    def _watch(self, slots, workers: int, outcome: _PoolOutcome) -> None:
        now = time.monotonic()
        for k in range(workers):
            pid, index, phase = slots[FIELDS * k], slots[FIELDS * k + 1], slots[FIELDS * k + 3]
            if index < 0 or pid <= 0:
                continue
            elapsed = now - slots[FIELDS * k + 2]
            if elapsed > self.kill_after and slots[FIELDS * k + 1] == index \
                    and slots[FIELDS * k + 3] == phase:
                what = "its judge" if phase == JUDGING else "sample"
                _log.warning("%s %d ran %.1f s (budget %g s): killing its worker %d", what,
                             int(index), elapsed, self.batch.options.run_wall_budget_s, int(pid))
                outcome.killed[int(index)] = elapsed
                if phase == JUDGING:
                    outcome.killed_judging.add(int(index))
                _kill_pid(int(pid))

    def _diagnose(self, pool, processes, slots, workers: int, outcome: _PoolOutcome) -> None:
        """Which samples were running in a worker that died, and how it died."""
        manager = getattr(pool, "_executor_manager_thread", None)
        if manager is not None:
            # The broken executor reaps its workers in this thread; polling them at the same
            # time races it, and under forkserver a status read twice at once is lost (Python
            # then reports exit code 255): let it finish first.
            manager.join(timeout=REAP_S)
        deadline = time.monotonic() + REAP_S
        while any(p.exitcode is None for p in processes) and time.monotonic() < deadline:
            time.sleep(0.01)
        ended = {p.pid: p.exitcode for p in processes}  # None: still running, killed here
        _kill(processes)
        codes = {p.pid: p.exitcode for p in processes}
        outcome.exit_codes = tuple(codes.values())
        outcome.started = any(slots[FIELDS * k] > 0 for k in range(workers))
        running = {}
        for k in range(workers):
            pid, index = int(slots[FIELDS * k]), slots[FIELDS * k + 1]
            if index == BUILDING:  # stopped while building (SIGTERM once another worker died,
                # or killed here) is no death of its build
                outcome.building |= ended.get(pid) not in (None, -signal.SIGTERM)
            elif index >= 0 and int(index) not in outcome.killed:
                running[int(index)] = codes.get(pid)
        # Once one worker has died the executor stops the others with SIGTERM: a sample whose
        # worker ended otherwise is a suspect; if none did (the culprit was SIGTERMed from
        # outside) every running sample is, unless the watchdog's kill explains the break.
        died = {i: c for i, c in running.items() if c != -signal.SIGTERM}
        if not died and not outcome.killed:
            died = running
        for index, code in died.items():
            outcome.died[index] = f"its worker process died while running it ({_exit(code)})"


def _notice_dead_workers(processes: list, outcome: _PoolOutcome) -> None:
    """Declare the pool broken if a worker has been dead for REAP_S and the executor has not
    noticed (its manager thread blocks reading a result the worker died writing)."""
    if not any(p.exitcode is not None for p in processes):
        outcome.dead_since = None
        return
    now = time.monotonic()
    outcome.dead_since = outcome.dead_since or now
    if now - outcome.dead_since > REAP_S:
        _log.error("a worker process died and the process pool did not notice; stopping it")
        outcome.broken = True


def _payload(batch: Batch) -> bytes:
    """The batch without its session, pickled once for every task; a factory or judge that does
    not pickle is named (check_picklable) before any work starts."""
    try:
        return dumps_for_workers(Batch(batch.factory, batch.judge, batch.samples, batch.options,
                                       batch.num_metrics))
    except Exception:
        check_picklable(batch.factory, batch.judge,
                        f"start_method {batch.options.start_method!r}", dumps_for_workers)
        raise


def _new_pool(context, workers: int, batch: Batch | None = None) -> LivePool:
    """A pool whose workers claim the slots of its state (``batch``: under "fork" only)."""
    slots = context.Array("d", FIELDS * workers, lock=False)
    for k in range(workers):
        slots[FIELDS * k], slots[FIELDS * k + 1] = -1.0, IDLE
    counter = context.Value("i", 0)
    return LivePool(context, workers, init_worker, (slots, counter, batch), state=slots)


def _release(pool: ProcessPoolExecutor, processes: list) -> None:
    """Stop every worker and let the executor's manager thread end, whatever it is doing."""
    _kill(processes)
    for process in processes:
        process.join(timeout=REAP_S)
    manager = getattr(pool, "_executor_manager_thread", None)
    if manager is not None:
        manager.join(timeout=REAP_S)
        writer = getattr(getattr(pool, "_result_queue", None), "_writer", None)
        if manager.is_alive() and writer is not None:
            # It waits for the rest of a message a killed worker never sent; this process
            # holds the last write end of that pipe: closing it gives the reader EOF.
            writer.close()
    pool.shutdown(wait=True, cancel_futures=True)


def _os_threads() -> int:
    try:
        return len(os.listdir("/proc/self/task"))
    except OSError:  # not Linux
        return 0


def _let_threads_exit(before: int) -> None:
    """Wait (at most THREAD_EXIT_S) for the pool's joined threads to leave the OS too: a later
    pool under "fork" would otherwise see them and warn that the process is multi-threaded."""
    deadline = time.monotonic() + THREAD_EXIT_S
    while _os_threads() > before and time.monotonic() < deadline:
        time.sleep(0.001)


def _succeeded(future) -> bool:
    return future.done() and not future.cancelled() and future.exception() is None


def _kill(processes) -> None:
    for process in processes:
        if process.exitcode is None:
            _kill_pid(process.pid)


def _kill_pid(pid: int) -> None:
    try:
        os.kill(pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


def _exit(code) -> str:
    if code is None:
        return "exit code unknown"
    if code < 0:
        try:
            return f"exit code {code}: killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"exit code {code}"
    return f"exit code {code}"
