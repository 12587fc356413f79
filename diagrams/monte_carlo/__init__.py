"""Monte-Carlo simulation of closed loops: reproducible, supervised, and it keeps every result.

API (what a caller provides)
----------------------------
factory
    An object with ``build() -> ClosedLoop`` (diagrams/closed_loop.py), e.g. a
    frozen dataclass holding plain data. Diagrams do not pickle: each worker
    process builds the closed loop once and reuses ONE Simulator for all its
    runs (session.py). ``ClosedLoop.plant`` is the system whose continuous
    state is set to the sample's initial state; every logger in
    ``ClosedLoop.loggers()`` is cleared before, and read after, each run.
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
  died twice) is a :class:`SampleError` in ``result.errors`` while every
  other sample is kept. Its stage says where it arose: a judge that raises
  (also ``KeyboardInterrupt`` from its own code) or hangs is stage "judge",
  never blamed on the simulator.
- It never hangs: a build() that raises fails the call at once
  (:class:`~systems.errors.ClosedLoopBuildError`, naming the factory); a run
  is bounded by the state bound and wall-clock budget of the options; a
  worker stuck inside Drake, or in its judge, is killed; a dead worker's samples
  are retried (pool_backend.py); Ctrl-C stops every worker and raises
  :class:`~systems.errors.MonteCarloInterrupted` with the partial result (every
  chunk that finished, on every backend).

The unit of work is the pure function :func:`simulate_chunk` (factory, judge,
samples, options -> :class:`ChunkResult`), so ``executor=`` accepts any
``concurrent.futures.Executor`` (executor_backend.py), and a Dask cluster
through :class:`~systems.executors.DaskExecutor` with the guarantees above as
far as Dask allows (dask_backend.py). The result is the same, bit for bit, on
every backend.

Modules
-------
runner.py          ``run_monte_carlo``: checks, chunks, collects
result.py          ``MonteCarloResult``, ``InputBoundSummary``
records.py         ``RunRecord``, ``Verdict``, ``SampleError``, ``Judge``; verdict and stage names
inputs.py          ``MonteCarloSamples``, ``MonteCarloOptions`` (validated)
session.py         ``SimulationSession`` (one Simulator, many runs), ``simulate_chunk``
batch.py           ``Batch``: what every backend receives
backends.py        which backend runs a batch
pool_backend.py    the supervised process pool (the default), pool_worker.py its worker side
dask_backend.py    supervised chunks on a Dask cluster, dask_worker.py its worker side
executor_backend.py  chunks on any caller's ``concurrent.futures.Executor``
"""

from diagrams.monte_carlo.inputs import START_METHODS, MonteCarloOptions, MonteCarloSamples
from diagrams.monte_carlo.records import (
    ERROR,
    FAILURE,
    INPUT_SIGNAL,
    STAGE_BUDGET,
    STAGE_INTERRUPTED,
    STAGE_JUDGE,
    STAGE_SIMULATE,
    STAGE_WORKER,
    STAGES,
    STATE_SIGNAL,
    SUCCESS,
    TRACKING_ERROR_SIGNAL,
    VERDICTS,
    Judge,
    LoggedSignal,
    RunRecord,
    SampleError,
    Verdict,
)
from diagrams.monte_carlo.result import BOUND_METRICS, InputBoundSummary, MonteCarloResult
from diagrams.monte_carlo.runner import run_monte_carlo
from diagrams.monte_carlo.session import (
    ChunkResult,
    ClosedLoopFactory,
    SimulationSession,
    simulate_chunk,
)

__all__ = [
    "BOUND_METRICS", "ERROR", "FAILURE", "INPUT_SIGNAL", "STAGES", "STAGE_BUDGET",
    "STAGE_INTERRUPTED", "STAGE_JUDGE", "STAGE_SIMULATE", "STAGE_WORKER", "START_METHODS",
    "STATE_SIGNAL", "SUCCESS", "TRACKING_ERROR_SIGNAL", "VERDICTS", "ChunkResult",
    "ClosedLoopFactory", "InputBoundSummary", "Judge", "LoggedSignal", "MonteCarloOptions",
    "MonteCarloResult", "MonteCarloSamples", "RunRecord", "SampleError", "SimulationSession",
    "Verdict", "run_monte_carlo", "simulate_chunk",
]
