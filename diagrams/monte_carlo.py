"""Monte-Carlo simulation of closed loops: reproducible, supervised, and it keeps every result.

API (what a caller provides)
----------------------------
factory
    An object with ``build() -> ClosedLoop`` (diagrams/closed_loop.py), e.g. a
    frozen dataclass holding plain data. Diagrams do not pickle: each worker
    process builds the closed loop once and reuses ONE Simulator for all its
    runs (diagrams/simulation_session.py). ``ClosedLoop.plant`` is the system
    whose continuous state is set to the sample's initial state; every logger
    in ``ClosedLoop.loggers()`` is cleared before, and read after, each run.
    If ``has_random_sources`` the diagram is seeded per run with the sample's
    seed, else reset with ``SetDefaultContext``.
samples
    :class:`MonteCarloSamples`: initial states (N, n), start and end times,
    seeds, validated on construction. Draw them in the parent with a seeded
    Generator (diagrams/initial_states.py does): results then do not depend on
    how the samples are split over workers.
judge
    A callable ``judge(record: RunRecord) -> Verdict`` with an attribute
    ``metric_names: tuple[str, ...]``; ``Verdict.metrics`` has one float per name.

    >>> result = run_monte_carlo(factory, judge, samples, MonteCarloOptions(workers=2))
    >>> result.success_rate, result.metric("final_error"), result.errors

Guarantees
----------
- The result is identical, bit for bit, for any worker count, chunk size and
  start method (each run depends only on its sample).
- Every sample gets a verdict, "success", "failure" or "error"; an error
  (the simulator or the judge raised, the run exceeded its budget, its worker
  died twice) is a :class:`~diagrams.records.SampleError` in
  ``result.errors`` while every other sample is kept.
- It never hangs: a build() that raises fails the call at once
  (:class:`~systems.errors.ClosedLoopBuildError`, naming the factory); a run
  is bounded by the state bound and wall-clock budget of the options; a
  worker stuck inside Drake is killed; a dead worker's samples are retried
  (diagrams/process_pool.py); Ctrl-C stops every worker and raises
  :class:`~systems.errors.MonteCarloInterrupted` with the partial result.

The unit of work is the pure function :func:`simulate_chunk` (factory, judge,
samples, options -> :class:`ChunkResult`), so ``executor=`` accepts any
``concurrent.futures.Executor`` (diagrams/executors.py), and a Dask cluster
through :class:`~systems.executors.DaskExecutor` with the guarantees above as
far as Dask allows (diagrams/dask_runs.py). The result is the same, bit for
bit, on every engine.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable
from concurrent.futures import Executor
from dataclasses import dataclass

import numpy as np

from diagrams.engines import run_batch
from diagrams.executors import InProcessExecutor  # noqa: F401 (re-exported)
from diagrams.monte_carlo_setup import (  # noqa: F401 (re-exported)
    START_METHODS,
    MonteCarloOptions,
    MonteCarloSamples,
)
from diagrams.pool_worker import Batch
from diagrams.records import (  # noqa: F401 (re-exported)
    ERROR,
    STAGE_INTERRUPTED,
    SUCCESS,
    Judge,
    LoggedSignal,
    RunRecord,
    SampleError,
    Verdict,
)
from diagrams.simulation_session import (  # noqa: F401 (re-exported)
    ChunkResult,
    ClosedLoopFactory,
    SimulationSession,
    describe,
    simulate_chunk,
)
from systems.errors import DimensionError, MonteCarloInterrupted, ParameterError
from systems.executors import DaskExecutor
from systems.validation import instance_of

_log = logging.getLogger(__name__)

ProgressCallback = Callable[[str, int, int], None]

BOUND_METRICS = ("fraction_over_bound", "max_bound_excess")
"""Metrics a judge reports for input-bound excess (TrackingJudge does)."""


@dataclass(frozen=True)
class InputBoundSummary:
    """How often, and by how much, the applied input left the plant's input box.

    Attributes
    ----------
    runs : int
        Runs whose input was logged.
    runs_over_bound : int
        Runs with at least one logged step outside the box.
    max_excess : float
        Largest max(u - u_upper, u_lower - u) over every step of every run.
    mean_fraction_of_steps : float
        Mean over those runs of the fraction of their steps outside the box.
    """

    runs: int
    runs_over_bound: int
    max_excess: float
    mean_fraction_of_steps: float

    @property
    def fraction_of_runs(self) -> float:
        return self.runs_over_bound / self.runs if self.runs else float("nan")

    def describe(self) -> str:
        return (f"input outside the plant's box in {self.runs_over_bound} of {self.runs} runs "
                f"(max excess {self.max_excess:.3g}, {self.mean_fraction_of_steps:.1%} of their "
                "steps on average)")


@dataclass(frozen=True, eq=False)
class MonteCarloResult:
    """Per-sample outcomes (arrays indexed like the samples) and timing.

    Attributes
    ----------
    verdicts : ndarray (N,) of str
        "success", "failure" or "error" (diagrams/records.py).
    metrics : ndarray (N, len(metric_names))
        The judge's metrics; NaN where the judge did not run.
    final_states : ndarray (N, n)
    failures : tuple of str
        Per sample: "" for a run that finished, else why it stopped or erred.
    errors : tuple of SampleError
        One per "error" verdict, by index.
    trajectories : tuple of RunRecord
        The first ``keep_trajectories`` runs.
    workers : int
        Worker processes that ran (after clamping to the CPU count), the Dask
        cluster's workers at the start with a DaskExecutor, or 0 with another
        executor.
    engine : str
        "process pool (<start method>)", the DaskExecutor's description (e.g.
        "dask LocalCluster (2 workers x 1 thread)") or the executor's class name.
    """

    samples: MonteCarloSamples
    metric_names: tuple[str, ...]
    verdicts: np.ndarray
    metrics: np.ndarray
    final_states: np.ndarray
    failures: tuple[str, ...]
    errors: tuple[SampleError, ...]
    trajectories: tuple[RunRecord, ...]
    wall_s: float
    simulation_s: float
    workers: int
    engine: str
    interrupted: bool = False

    @property
    def success(self) -> np.ndarray:
        return self.verdicts == SUCCESS

    @property
    def num_runs(self) -> int:
        return int(self.verdicts.size)

    @property
    def num_errors(self) -> int:
        return len(self.errors)

    @property
    def success_rate(self) -> float:
        """Successes over all samples (an error counts as no success)."""
        if not self.num_runs:
            raise ParameterError("MonteCarloResult has no runs; a success rate is undefined")
        return float(np.mean(self.success))

    @property
    def error_rate(self) -> float:
        return self.num_errors / self.num_runs if self.num_runs else float("nan")

    @property
    def ms_per_run(self) -> float:
        return 1e3 * self.wall_s / max(self.num_runs, 1)

    def metric(self, name: str) -> np.ndarray:
        if name not in self.metric_names:
            raise ParameterError(f"unknown metric {name!r}; metrics are {self.metric_names}")
        return self.metrics[:, self.metric_names.index(name)]

    def input_bound_summary(self) -> InputBoundSummary | None:
        """Input-bound excess over the runs (None if the judge does not report it)."""
        if not all(name in self.metric_names for name in BOUND_METRICS):
            return None
        fraction, excess = (self.metric(name) for name in BOUND_METRICS)
        logged = np.isfinite(fraction)
        over = logged & (fraction > 0)
        return InputBoundSummary(
            runs=int(np.count_nonzero(logged)), runs_over_bound=int(np.count_nonzero(over)),
            max_excess=float(np.max(excess[logged])) if logged.any() else float("nan"),
            mean_fraction_of_steps=float(np.mean(fraction[over])) if over.any() else 0.0)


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

    def result(self, wall_s: float, workers: int, engine: str,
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
            engine=engine, interrupted=interrupted)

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
        See the module docstring.
    progress : callable, optional
    label : str
    executor : concurrent.futures.Executor, optional
        Default: a supervised process pool of ``options.workers`` processes.
        A :class:`~systems.executors.DaskExecutor` (``open_executor`` makes one)
        runs the chunks on a Dask cluster, supervised (diagrams/dask_runs.py says
        which guarantees hold there). Any other executor runs
        :func:`simulate_chunk` calls (diagrams/executors.py says what it gives
        up); ``InProcessExecutor()`` runs in this process.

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
    workers, engine = _engine(executor, options, len(ranges))
    try:
        run_batch(executor, batch, ranges, workers, session, collector.add)
    except KeyboardInterrupt:
        partial = collector.result(time.perf_counter() - start, workers, engine, interrupted=True)
        raise MonteCarloInterrupted(f"{label}: interrupted after {collector.done} of {total} "
                                    "samples; every worker has stopped", partial) from None
    result = collector.result(time.perf_counter() - start, workers, engine)
    _log_outcome(label, result)
    return result


def _engine(executor: Executor | None, options: MonteCarloOptions,
            chunks: int) -> tuple[int, str]:
    """(worker processes or Dask workers, engine name) of the result."""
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
              result.wall_s, result.engine, float(np.mean(result.success)), result.num_errors)
    if result.errors:
        _log.warning("%s: %d of %d samples have verdict 'error'; first: %s", label,
                     result.num_errors, result.num_runs, result.errors[0].describe())


__all__ = ["ChunkResult", "InProcessExecutor", "InputBoundSummary", "MonteCarloOptions",
           "MonteCarloResult", "MonteCarloSamples", "RunRecord", "SampleError", "Verdict",
           "run_monte_carlo", "simulate_chunk"]
