"""Monte-Carlo simulation of closed loops, over worker processes, reproducible for any worker count.

API (what a caller provides)
----------------------------
factory
    A picklable object with ``build() -> ClosedLoop`` (diagrams/closed_loop.py),
    e.g. a frozen dataclass holding plain data. Diagrams do not pickle: each
    worker process calls ``build()`` once and reuses ONE Simulator for all its
    runs. ``ClosedLoop.plant`` is the system whose continuous state is set to
    the sample's initial state; every logger in ``ClosedLoop.loggers()`` is
    cleared before, and read after, each run. If ``has_random_sources`` the
    diagram is seeded per run with ``SetRandomContext(context,
    RandomGenerator(seed))``, else reset with ``SetDefaultContext``, so
    controller discrete state (e.g. a held input) starts from its default.
samples
    :class:`MonteCarloSamples`: initial states (N, n), start and end times
    (N,), seeds (N,). Draw them all in the parent with a seeded Generator
    (diagrams/initial_states.py does): results then do not depend on how
    the samples are split over workers.
judge
    A picklable callable ``judge(record: RunRecord) -> Verdict`` with an
    attribute ``metric_names: tuple[str, ...]``; ``Verdict.metrics`` has one
    float per name. ``record.signals[name]`` holds the logged
    ``LoggedSignal(times, values)`` of each logger; ``record.failure`` is the
    simulator's error message if the run raised (the run then counts as a
    failure whatever the judge says).

    >>> result = run_monte_carlo(factory, judge, samples, MonteCarloOptions(workers=2))
    >>> result.success_rate, result.metric("final_error")

The unit of work is the pure function :func:`simulate_chunk` (factory, judge,
samples, options -> :class:`ChunkResult`), so a distributed engine can run the
same chunks. Each run re-applies the SimulatorConfig (which installs a fresh
integrator), sets time and state, then ``Initialize()`` and ``AdvanceTo``: a
run's result depends only on its sample.
"""

from __future__ import annotations

import logging
import multiprocessing
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig

from diagrams.records import Judge, LoggedSignal, RunRecord, Verdict  # noqa: F401 (re-exported)
from systems.errors import DimensionError, ParameterError

if TYPE_CHECKING:
    from diagrams.closed_loop import ClosedLoop

_log = logging.getLogger(__name__)

START_METHODS = ("fork", "forkserver", "spawn")
ProgressCallback = Callable[[str, int, int], None]


class ClosedLoopFactory(Protocol):
    def build(self) -> ClosedLoop: ...


@dataclass(frozen=True, eq=False)
class MonteCarloSamples:
    """Run i starts at (start_times[i], initial_states[i]) and ends at end_times[i]."""

    initial_states: np.ndarray
    start_times: np.ndarray
    end_times: np.ndarray
    seeds: np.ndarray

    def __post_init__(self):
        x = np.atleast_2d(np.asarray(self.initial_states, dtype=float))
        count = x.shape[0]
        arrays = {}
        for name, dtype in (("start_times", float), ("end_times", float), ("seeds", np.int64)):
            a = np.asarray(getattr(self, name), dtype=dtype).reshape(-1)
            if a.size != count:
                raise DimensionError(f"MonteCarloSamples.{name} has {a.size} entries, "
                                     f"initial_states has {count} rows")
            arrays[name] = a
        if np.any(arrays["end_times"] < arrays["start_times"]):
            raise ParameterError("MonteCarloSamples: every end time must be >= its start time")
        if np.any(arrays["seeds"] < 0):
            raise ParameterError("MonteCarloSamples.seeds must be >= 0")
        object.__setattr__(self, "initial_states", x)
        for name, a in arrays.items():
            object.__setattr__(self, name, a)

    def __len__(self) -> int:
        return int(self.initial_states.shape[0])

    def take(self, start: int, stop: int) -> MonteCarloSamples:
        """Samples start..stop-1."""
        part = slice(start, stop)
        return MonteCarloSamples(self.initial_states[part], self.start_times[part],
                                 self.end_times[part], self.seeds[part])


@dataclass(frozen=True)
class MonteCarloOptions:
    """Options of :func:`run_monte_carlo`.

    Attributes
    ----------
    workers : int
        Worker processes; 1 runs in this process.
    chunk_size : int
        Runs per unit of work (progress is reported per chunk).
    start_method : str
        multiprocessing start method: "fork" (fast start-up, the default on
        Linux), "forkserver" or "spawn" (the factory must then pickle).
    integration_scheme, accuracy, max_step_size : str, float, float
        The SimulatorConfig of every run.
    keep_trajectories : int
        Keep the full RunRecord (logged signals) of the first k samples.
    """

    workers: int = 1
    chunk_size: int = 50
    start_method: str = "fork"
    integration_scheme: str = "runge_kutta3"
    accuracy: float = 1e-4
    max_step_size: float = 0.1
    keep_trajectories: int = 0

    def __post_init__(self):
        if self.workers < 1 or self.chunk_size < 1 or self.keep_trajectories < 0:
            raise ParameterError("MonteCarloOptions: workers, chunk_size >= 1 and "
                                 "keep_trajectories >= 0 are required")
        if self.start_method not in START_METHODS:
            raise ParameterError(f"MonteCarloOptions.start_method must be one of {START_METHODS}, "
                                 f"got {self.start_method!r}")
        if not (self.accuracy > 0 and self.max_step_size > 0):
            raise ParameterError("MonteCarloOptions: accuracy and max_step_size must be > 0")

    def simulator_config(self) -> SimulatorConfig:
        return SimulatorConfig(integration_scheme=self.integration_scheme,
                               accuracy=self.accuracy, max_step_size=self.max_step_size,
                               use_error_control=True)


@dataclass(frozen=True, eq=False)
class ChunkResult:
    """Results of one unit of work, samples first_index .. first_index + k - 1."""

    first_index: int
    success: np.ndarray
    metrics: np.ndarray
    final_states: np.ndarray
    failures: tuple[str, ...]
    kept: tuple[RunRecord, ...]
    simulation_s: float


@dataclass(frozen=True, eq=False)
class MonteCarloResult:
    """Per-sample outcomes (arrays indexed like the samples) and timing."""

    samples: MonteCarloSamples
    metric_names: tuple[str, ...]
    success: np.ndarray
    metrics: np.ndarray
    final_states: np.ndarray
    failures: tuple[str, ...]
    trajectories: tuple[RunRecord, ...]
    wall_s: float
    simulation_s: float
    workers: int
    start_method: str

    @property
    def num_runs(self) -> int:
        return int(self.success.size)

    @property
    def success_rate(self) -> float:
        return float(np.mean(self.success)) if self.success.size else float("nan")

    @property
    def ms_per_run(self) -> float:
        return 1e3 * self.wall_s / max(self.num_runs, 1)

    def metric(self, name: str) -> np.ndarray:
        if name not in self.metric_names:
            raise ParameterError(f"unknown metric {name!r}; metrics are {self.metric_names}")
        return self.metrics[:, self.metric_names.index(name)]


class _Session:
    """One built closed loop and one Simulator, reused for many runs."""

    def __init__(self, factory: ClosedLoopFactory, options: MonteCarloOptions):
        self.loop = factory.build()
        self.simulator = Simulator(self.loop.diagram)
        self.context = self.simulator.get_mutable_context()
        self.config = options.simulator_config()
        self.loggers = self.loop.loggers()

    def run(self, index: int, x0: np.ndarray, t0: float, t_end: float, seed: int) -> RunRecord:
        diagram, context = self.loop.diagram, self.context
        ApplySimulatorConfig(self.config, self.simulator)
        if self.loop.has_random_sources:
            diagram.SetRandomContext(context, RandomGenerator(int(seed)))
        else:
            diagram.SetDefaultContext(context)
        context.SetTime(float(t0))
        self.loop.set_state(context, x0)
        for logger in self.loggers.values():
            logger.FindMutableLog(context).Clear()
        failure = ""
        try:
            self.simulator.Initialize()
            self.simulator.AdvanceTo(float(t_end))
        except (RuntimeError, ValueError) as error:  # a failed run is a result, not a crash
            # Drake reports step-size collapse as RuntimeError, and symbolic domain errors
            # (sqrt, log of a negative number) as ValueError.
            failure = str(error).splitlines()[0] if str(error) else type(error).__name__
        signals = {}
        for name, logger in self.loggers.items():
            log = logger.FindLog(context)
            signals[name] = LoggedSignal(np.array(log.sample_times()), np.array(log.data()))
        return RunRecord(index=index, start_time=float(t0), end_time=float(context.get_time()),
                         initial_state=np.array(x0, dtype=float),
                         final_state=self.loop.get_state(context), signals=signals,
                         failure=failure)

    def run_chunk(self, judge: Judge, samples: MonteCarloSamples, first_index: int,
                  keep_below: int) -> ChunkResult:
        start = time.perf_counter()
        count = len(samples)
        success = np.zeros(count, dtype=bool)
        metrics = np.full((count, len(judge.metric_names)), np.nan)
        finals = np.full(samples.initial_states.shape, np.nan)
        failures, kept = [], []
        for k in range(count):
            record = self.run(first_index + k, samples.initial_states[k], samples.start_times[k],
                              samples.end_times[k], samples.seeds[k])
            verdict = judge(record)
            if len(verdict.metrics) != len(judge.metric_names):
                raise DimensionError(f"judge returned {len(verdict.metrics)} metrics for names "
                                     f"{judge.metric_names}")
            success[k] = verdict.success and not record.failure
            metrics[k] = verdict.metrics
            finals[k] = record.final_state
            failures.append(record.failure)
            if record.index < keep_below:
                kept.append(record)
        return ChunkResult(first_index, success, metrics, finals, tuple(failures), tuple(kept),
                           time.perf_counter() - start)


def simulate_chunk(factory: ClosedLoopFactory, judge: Judge, samples: MonteCarloSamples,
                   options: MonteCarloOptions, first_index: int = 0) -> ChunkResult:
    """The unit of work: build the closed loop, run ``samples`` on one Simulator, judge each."""
    return _Session(factory, options).run_chunk(judge, samples, first_index,
                                                options.keep_trajectories)


# Per-process state of a worker: the session is built once by the pool initializer.
_worker_session: _Session | None = None
_worker_judge: Judge | None = None
_worker_keep: int = 0


def _init_worker(factory: ClosedLoopFactory, judge: Judge, options: MonteCarloOptions) -> None:
    global _worker_session, _worker_judge, _worker_keep
    _worker_session = _Session(factory, options)
    _worker_judge = judge
    _worker_keep = options.keep_trajectories


def _run_in_worker(task: tuple[int, MonteCarloSamples]) -> ChunkResult:
    first_index, samples = task
    return _worker_session.run_chunk(_worker_judge, samples, first_index, _worker_keep)


def run_monte_carlo(
    factory: ClosedLoopFactory,
    judge: Judge,
    samples: MonteCarloSamples,
    options: MonteCarloOptions,
    progress: ProgressCallback | None = None,
    label: str = "monte carlo",
) -> MonteCarloResult:
    """Simulate every sample, ``options.workers`` processes, ``progress(label, done, total)``.

    Returns
    -------
    MonteCarloResult
        Identical (bit for bit) for any number of workers and chunk size.
    """
    total = len(samples)
    tasks = [(i, samples.take(i, min(i + options.chunk_size, total)))
             for i in range(0, total, options.chunk_size)]
    start = time.perf_counter()
    chunks: list[ChunkResult] = []
    if progress is not None:
        progress(label, 0, total)
    if options.workers == 1 or len(tasks) <= 1:
        session = _Session(factory, options)
        for first, part in tasks:
            chunks.append(session.run_chunk(judge, part, first, options.keep_trajectories))
            _report(progress, label, chunks, total)
    else:
        context = multiprocessing.get_context(options.start_method)
        workers = min(options.workers, len(tasks))
        with context.Pool(workers, initializer=_init_worker,
                          initargs=(factory, judge, options)) as pool:
            for chunk in pool.imap(_run_in_worker, tasks):
                chunks.append(chunk)
                _report(progress, label, chunks, total)
    wall = time.perf_counter() - start
    _log.info("%s: %d runs in %.3f s on %d worker(s)", label, total, wall, options.workers)
    return _merge(samples, judge, chunks, wall, options)


def _report(progress, label, chunks, total) -> None:
    if progress is not None:
        progress(label, sum(c.success.size for c in chunks), total)


def _merge(samples, judge, chunks, wall, options) -> MonteCarloResult:
    n = samples.initial_states.shape[1]
    if chunks:
        success = np.concatenate([c.success for c in chunks])
        metrics = np.concatenate([c.metrics for c in chunks])
        finals = np.concatenate([c.final_states for c in chunks])
    else:
        success = np.zeros(0, dtype=bool)
        metrics = np.zeros((0, len(judge.metric_names)))
        finals = np.zeros((0, n))
    return MonteCarloResult(
        samples=samples, metric_names=tuple(judge.metric_names), success=success,
        metrics=metrics, final_states=finals,
        failures=tuple(f for c in chunks for f in c.failures),
        trajectories=tuple(r for c in chunks for r in c.kept), wall_s=wall,
        simulation_s=float(sum(c.simulation_s for c in chunks)), workers=options.workers,
        start_method=options.start_method,
    )
