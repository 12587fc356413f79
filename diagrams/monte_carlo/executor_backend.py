"""Chunks of runs on a caller's ``concurrent.futures.Executor`` (e.g. ``InProcessExecutor``).

``run_monte_carlo(..., executor=...)`` hands each chunk to the executor as the
pure call ``simulate_chunk(factory, judge, samples, options, first_index,
session_key)``: any executor works, e.g. a ``ProcessPoolExecutor`` of your
own, a ``ThreadPoolExecutor``, ``systems.executors.InProcessExecutor`` (this
process, this thread) or a Dask distributed ``Client``'s executor
(``client.get_executor()``). The ``session_key`` (one per batch) lets a
worker that already built the closed loop for this batch reuse it. (A
:class:`~systems.executors.DaskExecutor` does not come here: its batches are
supervised on the cluster, dask_backend.py.)

What a caller's executor gives up compared with the default supervised pool
(pool_backend.py): the runner cannot kill a worker stuck inside one
Drake integration step (only the run's own monitor budget applies), cannot
retry work lost with a dead worker (a broken executor's unfinished samples
become errors with stage "worker"), and on Ctrl-C can only cancel the chunks
not yet started. On Ctrl-C every chunk that had finished is kept in the
partial result, also those an executor ran inside ``submit``
(``InProcessExecutor`` runs each chunk there, before the next is submitted).
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, BrokenExecutor, Executor, Future, wait

from diagrams.monte_carlo.batch import Batch
from diagrams.monte_carlo.pool_backend import POLL_S
from diagrams.monte_carlo.records import STAGE_WORKER, SampleError
from diagrams.monte_carlo.session import ChunkResult, simulate_chunk
from systems.errors import ClosedLoopBuildError


def run_on_executor(executor: Executor, batch: Batch, ranges: list[tuple[int, int]],
                    session_key: str, on_chunk: Callable[[ChunkResult], None]) -> None:
    """Submit every range to ``executor``; every sample ends in ``on_chunk`` (on Ctrl-C or a
    fatal error, every chunk that finished before it)."""
    futures: dict[Future, tuple[int, int]] = {}
    delivered: set[Future] = set()

    def deliver(future: Future) -> bool:
        delivered.add(future)  # before on_chunk, which may raise (a progress callback)
        return _deliver(future, futures[future], batch, on_chunk)

    try:
        for start, stop in ranges:
            futures[executor.submit(simulate_chunk, batch.factory, batch.judge,
                                    batch.samples.take(start, stop), batch.options, start,
                                    session_key)] = (start, stop)
        pending, broken = set(futures), False
        while pending and not broken:
            done, pending = wait(pending, timeout=POLL_S, return_when=FIRST_COMPLETED)
            for future in done:
                broken = deliver(future) or broken
        for future in pending:  # the executor broke: keep what finished, nothing more runs
            future.cancel()
            if future.done() and not future.cancelled():
                deliver(future)
            else:
                _errors(futures[future], batch, on_chunk, "BrokenExecutor",
                        "not run: the executor broke")
    except BaseException:  # Ctrl-C or a fatal error: cancel what has not started
        for future in futures:
            future.cancel()
        _keep_finished(futures, delivered, on_chunk)
        raise


def _keep_finished(futures: dict[Future, tuple[int, int]], delivered: set[Future],
                   on_chunk) -> None:
    """Hand every chunk that finished but was not delivered yet to on_chunk (for the partial
    result of an interrupted batch)."""
    for future in futures:
        if future not in delivered and future.done() and not future.cancelled() \
                and future.exception() is None:
            delivered.add(future)
            on_chunk(future.result())


def _deliver(future: Future, chunk: tuple[int, int], batch: Batch, on_chunk) -> bool:
    """Hand one finished chunk to on_chunk; True if the executor is broken."""
    try:
        result = future.result()
    except ClosedLoopBuildError:
        raise
    except BrokenExecutor as error:
        _errors(chunk, batch, on_chunk, type(error).__name__, f"the executor broke: {error}")
        return True
    except Exception as error:
        start, stop = chunk
        _errors(chunk, batch, on_chunk, type(error).__name__,
                f"the chunk of samples {start}..{stop - 1} raised: {error}")
        return False
    on_chunk(result)
    return False


def _errors(chunk: tuple[int, int], batch: Batch, on_chunk, kind: str, message: str) -> None:
    start, stop = chunk
    errors = [SampleError(i, int(batch.samples.seeds[i]), STAGE_WORKER, kind, message)
              for i in range(start, stop)]
    on_chunk(ChunkResult.of_errors(errors, batch.samples.num_states, batch.num_metrics))
