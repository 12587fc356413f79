"""The Monte-Carlo runner: simulate and judge every sample of a batch on a backend.

:func:`run_monte_carlo` checks its arguments, builds the closed loop once here
(a factory that fails, fails the call at once), splits the samples into
chunks of ``MonteCarloOptions.chunk_size``, hands them to the backend the
executor selects (backends.py) and assembles the chunks' results, in sample
order, into a :class:`~diagrams.monte_carlo.result.MonteCarloResult`. The
contract (factory, judge, samples; the guarantees) is the package's
docstring, diagrams/monte_carlo/__init__.py.
"""

from __future__ import annotations

import logging
import os
import time
from concurrent.futures import Executor

import numpy as np

from diagrams.monte_carlo.backends import run_batch
from diagrams.monte_carlo.batch import Batch
from diagrams.monte_carlo.inputs import MonteCarloOptions, MonteCarloSamples
from diagrams.monte_carlo.records import STAGE_INTERRUPTED, Judge, SampleError
from diagrams.monte_carlo.result import MonteCarloResult
from diagrams.monte_carlo.session import (
    ChunkResult,
    ClosedLoopFactory,
    SimulationSession,
    describe,
)
from systems.errors import DimensionError, MonteCarloInterrupted, ParameterError
from systems.executors import DaskExecutor
from systems.progress import ProgressCallback
from systems.validation import instance_of

_log = logging.getLogger(__name__)


class _Collector:
    """Gathers chunk results as they arrive, reports progress, assembles the result."""

    def __init__(self, samples: MonteCarloSamples, names: tuple[str, ...], progress, label):
        self.samples, self.names, self.progress, self.label = samples, names, progress, label
        self.chunks: dict[int, ChunkResult] = {}
        self.done = 0

    def add(self, chunk: ChunkResult) -> None:
        if chunk.first_index in self.chunks:
            raise RuntimeError(f"Monte-Carlo: samples from {chunk.first_index} arrived twice")
        self.chunks[chunk.first_index] = chunk
        self.done += chunk.count
        if self.progress is not None:
            self.progress(self.label, self.done, len(self.samples))

    def result(self, wall_s: float, workers: int, backend: str,
               interrupted: bool = False) -> MonteCarloResult:
        chunks = self._complete(interrupted)
        return MonteCarloResult(
            samples=self.samples, metric_names=self.names,
            verdicts=np.concatenate([c.verdicts for c in chunks]),
            metrics=np.concatenate([c.metrics for c in chunks]),
            final_states=np.concatenate([c.final_states for c in chunks]),
            failures=tuple(f for c in chunks for f in c.failures),
            errors=tuple(e for c in chunks for e in c.errors),
            trajectories=tuple(r for c in chunks for r in c.kept), wall_s=wall_s,
            simulation_s=float(sum(c.simulation_s for c in chunks)), workers=workers,
            backend=backend, interrupted=interrupted)

    def _complete(self, interrupted: bool) -> list[ChunkResult]:
        """The chunks in order, the gaps (samples never finished) as interrupted errors."""
        chunks, cursor = [], 0
        for first in sorted(self.chunks) + [len(self.samples)]:
            if first < cursor:
                raise RuntimeError(f"Monte-Carlo: sample {first} has two results; this is a bug "
                                   "of the runner")
            if first > cursor:
                if not interrupted:
                    raise RuntimeError(f"Monte-Carlo: samples {cursor}..{first - 1} have no "
                                       "result; this is a bug of the runner")
                chunks.append(ChunkResult.of_errors(
                    [SampleError(i, int(self.samples.seeds[i]), STAGE_INTERRUPTED,
                                 "KeyboardInterrupt", "not finished: the batch was interrupted")
                     for i in range(cursor, first)],
                    self.samples.num_states, len(self.names)))
            if first < len(self.samples):
                chunks.append(self.chunks[first])
                cursor = first + self.chunks[first].count
        return chunks


def run_monte_carlo(
    factory: ClosedLoopFactory,
    judge: Judge,
    samples: MonteCarloSamples,
    options: MonteCarloOptions,
    progress: ProgressCallback | None = None,
    label: str = "monte carlo",
    executor: Executor | None = None,
) -> MonteCarloResult:
    """Simulate and judge every sample; ``progress(label, done, total)`` after each chunk.

    Parameters
    ----------
    factory, judge, samples, options
        See the package docstring (diagrams/monte_carlo/__init__.py).
    progress : callable, optional
    label : str
    executor : concurrent.futures.Executor, optional
        Default: a supervised process pool of ``options.workers`` processes.
        A :class:`~systems.executors.DaskExecutor` (``open_executor`` makes one)
        runs the chunks on a Dask cluster, supervised (dask_backend.py says
        which guarantees hold there). Any other executor runs
        ``simulate_chunk`` calls (executor_backend.py says what it gives up);
        ``systems.executors.InProcessExecutor()`` runs in this process.

    Returns
    -------
    MonteCarloResult
        Identical (bit for bit) for any number of workers, chunk size and start method.

    Raises
    ------
    ParameterError, ParameterTypeError, DimensionError
        Bad arguments, e.g. no samples, or states of the wrong size for the plant.
    ClosedLoopBuildError
        If ``factory.build()`` fails (here or in a worker).
    MonteCarloInterrupted
        On Ctrl-C, after every local worker has stopped (on Dask: the chunks not
        started are cancelled, running ones stop before their next run);
        ``.partial`` holds what finished.
    """
    names = _check_arguments(factory, judge, samples, options, progress, executor)
    session = SimulationSession(factory, options)  # fails fast, here, on a bad factory
    if samples.num_states != session.state_size:
        raise DimensionError(f"MonteCarloSamples.initial_states have {samples.num_states} "
                             f"components; the closed loop's plant has {session.state_size}")
    total, size = len(samples), options.chunk_size
    ranges = [(i, min(i + size, total)) for i in range(0, total, size)]
    collector = _Collector(samples, names, progress, label)
    batch = Batch(factory, judge, samples, options, len(names), session)
    start = time.perf_counter()
    if progress is not None:
        progress(label, 0, total)
    workers, backend = _backend(executor, options, len(ranges))
    try:
        run_batch(executor, batch, ranges, workers, session, collector.add)
    except KeyboardInterrupt:
        partial = collector.result(time.perf_counter() - start, workers, backend,
                                   interrupted=True)
        raise MonteCarloInterrupted(f"{label}: interrupted after {collector.done} of {total} "
                                    "samples; every worker has stopped", partial) from None
    result = collector.result(time.perf_counter() - start, workers, backend)
    _log_outcome(label, result)
    return result


def _backend(executor: Executor | None, options: MonteCarloOptions,
             chunks: int) -> tuple[int, str]:
    """(worker processes or Dask workers, backend name) of the result."""
    if executor is None:
        return _effective_workers(options.workers, chunks), \
            f"process pool ({options.start_method})"
    if isinstance(executor, DaskExecutor):
        try:
            workers = executor.worker_count()
        except Exception:  # the scheduler does not answer: the batch's supervision decides
            workers = 0
        return workers, executor.description
    return 0, type(executor).__name__


def _check_arguments(factory, judge, samples, options, progress, executor) -> tuple[str, ...]:
    instance_of(samples, "run_monte_carlo samples", MonteCarloSamples)
    instance_of(options, "run_monte_carlo options", MonteCarloOptions)
    if len(samples) == 0:
        raise ParameterError("run_monte_carlo: samples is empty (0 samples), so there is no "
                             "success rate; give at least one sample")
    names = getattr(judge, "metric_names", None)
    if not callable(judge) or not isinstance(names, tuple | list) or \
            not all(isinstance(n, str) for n in names):
        raise ParameterError(f"run_monte_carlo judge {describe(judge)} must be callable with a "
                             "metric_names tuple of str")
    if progress is not None and not callable(progress):
        raise ParameterError(f"run_monte_carlo progress must be callable or None, got "
                             f"{describe(progress)}")
    if executor is not None:
        instance_of(executor, "run_monte_carlo executor", Executor)
    return tuple(names)


def _effective_workers(requested: int, chunks: int) -> int:
    cpus = os.cpu_count() or 1
    if requested > cpus:
        _log.warning("MonteCarloOptions.workers = %d exceeds the %d CPUs of this machine; "
                     "using %d worker processes", requested, cpus, cpus)
    return max(1, min(requested, cpus, chunks))


def _log_outcome(label: str, result: MonteCarloResult) -> None:
    _log.info("%s: %d runs in %.3f s on %s, success %.3f, %d errors", label, result.num_runs,
              result.wall_s, result.backend, float(np.mean(result.success)), result.num_errors)
    if result.errors:
        _log.warning("%s: %d of %d samples have verdict 'error'; first: %s", label,
                     result.num_errors, result.num_runs, result.errors[0].describe())

