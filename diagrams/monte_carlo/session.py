"""One closed loop and one Simulator, reused for many runs; the unit of work ``simulate_chunk``.

A :class:`SimulationSession` builds the factory's closed loop once and runs
sample after sample on the same Simulator. Each run re-applies the
SimulatorConfig (which installs a fresh integrator), resets the context
(``SetRandomContext`` with the sample's seed if the diagram has random
sources, else ``SetDefaultContext``), sets time and state, clears the
loggers, then ``Initialize()`` and ``AdvanceTo``: a run's result depends
only on its sample, never on the runs before it or on the worker.

During a run a Simulator monitor enforces the run budget of
:class:`~diagrams.monte_carlo.inputs.MonteCarloOptions` (state bound,
non-finite state, wall clock). Every exception of one sample, from the
simulator (including Drake's ``SystemExit``) or from the judge, becomes that
sample's :class:`~diagrams.monte_carlo.records.SampleError`; the chunk goes on.
The judge's own faults have stage "judge": it raised (also ``KeyboardInterrupt``
raised by its code, see interrupts.py; a Ctrl-C still stops the batch), broke
its contract, or ran longer than :func:`kill_after_s` (a backend's watchdog
kills a worker whose judge hangs; in this thread a judge that returns that late
is recorded as such).

:func:`simulate_chunk` (factory, judge, samples, options -> ChunkResult) is
a pure function of picklable data, so any ``concurrent.futures`` executor
(a process pool, a Dask client's executor) can run it; with a
``session_key`` it reuses the session it built for that key in this thread.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import EventStatus

from diagrams.monte_carlo.inputs import MonteCarloOptions, MonteCarloSamples
from diagrams.monte_carlo.interrupts import InterruptWatch
from diagrams.monte_carlo.records import (
    ERROR,
    FAILURE,
    STAGE_BUDGET,
    STAGE_JUDGE,
    STAGE_SIMULATE,
    SUCCESS,
    VERDICT_DTYPE,
    Judge,
    LoggedSignal,
    RunRecord,
    SampleError,
)
from systems.errors import ClosedLoopBuildError, DimensionError

MONITOR_CHECK_EVERY = 4
"""The run monitor looks at the state and the clock every this many steps (a check copies the
state vector: doing it every step would slow short runs)."""

_FACTORY_TEXT = 160

KILL_GRACE_S = 2.0
"""A run or a judge is stuck after run_wall_budget_s + max(KILL_GRACE_S, budget / 4) of wall
clock (:func:`kill_after_s`)."""

JUDGE_OVERRUN = "JudgeBudgetExceeded"
"""SampleError.exception_type of a judge that ran longer than kill_after_s (stage "judge")."""


class SimulatedLoop(Protocol):
    """What a session needs of a built closed loop (``diagrams.closed_loop.ClosedLoop`` has it)."""

    diagram: object
    plant: object
    has_random_sources: bool

    def loggers(self) -> dict: ...

    def plant_context(self, root_context): ...

    def set_state(self, root_context, x) -> None: ...

    def get_state(self, root_context): ...


class ClosedLoopFactory(Protocol):
    def build(self) -> SimulatedLoop: ...


class RunReporter(Protocol):
    """Told when each run starts, when its judge starts, and when both have ended (a worker's
    watchdog slot: a run or a judge going on past kill_after_s is killed and blamed on it)."""

    def started(self, index: int) -> None: ...

    def judging(self) -> None: ...

    def finished(self) -> None: ...


def describe(thing) -> str:
    """A short description of a factory or judge for messages: its type and a cut repr."""
    text = repr(thing)
    if len(text) > _FACTORY_TEXT:
        text = text[:_FACTORY_TEXT - 3] + "..."
    return text if text.startswith(type(thing).__name__) else f"{type(thing).__name__} {text}"


def kill_after_s(options: MonteCarloOptions) -> float:
    """Wall-clock seconds after which a run (or its judge, timed from its own start) is stuck:
    ``run_wall_budget_s + max(KILL_GRACE_S, run_wall_budget_s / 4)``."""
    budget = options.run_wall_budget_s
    return budget + max(KILL_GRACE_S, 0.25 * budget)


def overrun_error(index: int, seed: int, stage: str, seconds: float,
                  options: MonteCarloOptions, action: str = "") -> SampleError:
    """The error of sample ``index`` whose run (``stage`` "budget") or judge (``stage``
    "judge") was still going after ``seconds`` of wall clock; ``action`` says what was done,
    e.g. ": its worker was killed"."""
    budget = options.run_wall_budget_s
    if stage == STAGE_JUDGE:
        return SampleError(
            index, int(seed), STAGE_JUDGE, JUDGE_OVERRUN,
            f"the judge was still going after {seconds:.1f} s of wall clock on this run "
            f"(allowed {kill_after_s(options):.1f} s: MonteCarloOptions.run_wall_budget_s = "
            f"{budget:g} s plus grace){action}; make the judge return sooner or raise "
            "run_wall_budget_s")
    return SampleError(index, int(seed), STAGE_BUDGET, "RunBudgetExceeded",
                       f"the run was still going after {seconds:.1f} s of wall clock (budget "
                       f"{budget:g} s, MonteCarloOptions.run_wall_budget_s), stuck inside the "
                       f"simulator{action}")


def build_closed_loop(factory: ClosedLoopFactory) -> SimulatedLoop:
    """``factory.build()``, or ClosedLoopBuildError naming the factory and what went wrong."""
    if not callable(getattr(factory, "build", None)):
        raise ClosedLoopBuildError(f"the closed-loop factory {describe(factory)} has no build() "
                                   "method; pass an object whose build() returns a ClosedLoop")
    try:
        loop = factory.build()
    except (Exception, SystemExit) as error:  # Drake reports some errors as SystemExit
        raise ClosedLoopBuildError(
            f"the closed-loop factory {describe(factory)} failed: build() raised "
            f"{type(error).__name__}: {_first_line(error)}; fix the factory (every worker "
            "process calls build())") from error
    missing = [name for name in ("diagram", "plant", "loggers", "set_state", "get_state")
               if not hasattr(loop, name)]
    if missing:
        raise ClosedLoopBuildError(f"{describe(factory)}.build() returned {type(loop).__name__}, "
                                   f"not a ClosedLoop (it lacks {missing})")
    return loop


def _first_line(error: BaseException) -> str:
    text = str(error).strip()
    return text.splitlines()[0] if text else "(no message)"


@dataclass(frozen=True, eq=False)
class ChunkResult:
    """Results of one unit of work: samples first_index .. first_index + k - 1.

    ``verdicts`` holds "success" / "failure" / "error" per sample, ``errors`` a
    SampleError for each "error"; ``failures`` the run's early-stop reason or
    error text ("" for a run that finished).
    """

    first_index: int
    verdicts: np.ndarray
    metrics: np.ndarray
    final_states: np.ndarray
    failures: tuple[str, ...]
    errors: tuple[SampleError, ...]
    kept: tuple[RunRecord, ...]
    simulation_s: float

    @property
    def count(self) -> int:
        return int(self.verdicts.size)

    @classmethod
    def of_errors(cls, errors: list[SampleError], num_states: int,
                  num_metrics: int) -> ChunkResult:
        """A chunk of consecutive samples that all have verdict "error"."""
        count = len(errors)
        return cls(first_index=errors[0].index, verdicts=np.full(count, ERROR, dtype=VERDICT_DTYPE),
                   metrics=np.full((count, num_metrics), np.nan),
                   final_states=np.full((count, num_states), np.nan),
                   failures=tuple(f"{e.exception_type}: {e.message}" for e in errors),
                   errors=tuple(errors), kept=(), simulation_s=0.0)


class SimulationSession:
    """One built closed loop and one Simulator, reused for many runs."""

    def __init__(self, factory: ClosedLoopFactory, options: MonteCarloOptions):
        self.loop = build_closed_loop(factory)
        self.simulator = Simulator(self.loop.diagram)
        self.context = self.simulator.get_mutable_context()
        self.options = options
        self.config = options.simulator_config()
        self.loggers = self.loop.loggers()
        self.state_size = int(self.loop.plant_context(self.context)
                              .get_continuous_state_vector().size())

    def run(self, index: int, x0, t0: float, t_end: float,
            seed: int) -> tuple[RunRecord, SampleError | None]:
        """Simulate one sample; the error is None unless the simulator raised or ran out of time."""
        diagram, context = self.loop.diagram, self.context
        stops: list[tuple[str, str]] = []
        failure, error = "", None
        try:  # everything a sample can break is inside: its error is its own record
            ApplySimulatorConfig(self.config, self.simulator)
            if self.loop.has_random_sources:
                diagram.SetRandomContext(context, RandomGenerator(int(seed)))
            else:
                diagram.SetDefaultContext(context)
            context.SetTime(float(t0))
            self.loop.set_state(context, x0)
            for logger in self.loggers.values():
                logger.FindMutableLog(context).Clear()
            self.simulator.set_monitor(self._monitor(stops))
            self.simulator.Initialize()
            self.simulator.AdvanceTo(float(t_end))
        except (Exception, SystemExit) as raised:  # Drake reports some errors as SystemExit
            failure = f"{type(raised).__name__}: {_first_line(raised)}"
            error = SampleError(index, int(seed), STAGE_SIMULATE, type(raised).__name__,
                                _first_line(raised))
        if stops:
            kind, failure = stops[0]
            if kind == STAGE_BUDGET:
                error = SampleError(index, int(seed), STAGE_BUDGET, "RunBudgetExceeded", failure)
        elif not failure and context.get_time() < float(t_end):
            failure = f"the diagram stopped the run at t = {context.get_time():.6g}"
        signals = {}
        for name, logger in self.loggers.items():
            log = logger.FindLog(context)
            signals[name] = LoggedSignal(np.array(log.sample_times()), np.array(log.data()))
        record = RunRecord(index=index, start_time=float(t0), end_time=float(context.get_time()),
                           initial_state=np.array(x0, dtype=float),
                           final_state=self.loop.get_state(context), signals=signals,
                           failure=failure)
        return record, error

    def _monitor(self, stops: list):
        """The run budget as a Simulator monitor (see MonteCarloOptions)."""
        state = self.loop.plant_context(self.context).get_continuous_state_vector()
        bound = self.options.state_bound
        bound_squared = bound * bound
        budget = self.options.run_wall_budget_s
        deadline = time.perf_counter() + budget
        clock, diagram, succeeded = time.perf_counter, self.loop.diagram, EventStatus.Succeeded()
        every, steps = MONITOR_CHECK_EVERY, 0

        def stop(kind: str, reason: str):
            stops.append((kind, reason))
            return EventStatus.ReachedTermination(diagram, reason)

        def monitor(context):
            nonlocal steps
            steps += 1
            if steps % every:
                return succeeded
            x = state.CopyToVector()
            squared = x.dot(x)
            if not squared <= bound_squared or squared == np.inf:
                t = context.get_time()
                if not np.all(np.isfinite(x)):
                    return stop(FAILURE, f"the state became non-finite at t = {t:.6g}")
                if np.max(np.abs(x)) > bound:
                    return stop(FAILURE, f"the state left |x|_inf <= {bound:g} "
                                f"(MonteCarloOptions.state_bound) at t = {t:.6g}")
            if clock() > deadline:
                return stop(STAGE_BUDGET, f"the run exceeded its wall-clock budget of {budget:g} "
                            f"s (MonteCarloOptions.run_wall_budget_s) at simulated t = "
                            f"{context.get_time():.6g}")
            return succeeded

        return monitor

    def run_chunk(self, judge: Judge, samples: MonteCarloSamples, first_index: int,
                  reporter: RunReporter | None = None) -> ChunkResult:
        """Run and judge every sample of ``samples`` (global indices from ``first_index``)."""
        start = time.perf_counter()
        count, names = len(samples), tuple(judge.metric_names)
        if samples.num_states != self.state_size:
            raise DimensionError(f"initial states have {samples.num_states} components; the "
                                 f"closed loop's plant has {self.state_size}")
        verdicts = np.full(count, ERROR, dtype=VERDICT_DTYPE)
        metrics = np.full((count, len(names)), np.nan)
        finals = np.full(samples.initial_states.shape, np.nan)
        failures, errors, kept = [], [], []
        with InterruptWatch() as watch:
            for k in range(count):
                outcome = self._run_and_judge(judge, samples, first_index + k, k, names,
                                              reporter, watch)
                record, error, success, values = outcome
                if values is not None:
                    metrics[k] = values
                finals[k] = record.final_state
                if error is not None:
                    errors.append(error)
                    failures.append(record.failure or f"{error.exception_type}: {error.message}")
                else:
                    verdicts[k] = SUCCESS if success and not record.failure else FAILURE
                    failures.append(record.failure)
                if first_index + k < self.options.keep_trajectories:
                    kept.append(record)
        return ChunkResult(first_index, verdicts, metrics, finals, tuple(failures),
                           tuple(errors), tuple(kept), time.perf_counter() - start)

    def _run_and_judge(self, judge: Judge, samples: MonteCarloSamples, index: int, k: int,
                       names: tuple[str, ...], reporter: RunReporter | None,
                       watch: InterruptWatch):
        """(record, error or None, success, metrics or None) of row ``k`` (sample ``index``)."""
        seed = int(samples.seeds[k])
        if reporter is not None:
            reporter.started(index)
        record, error = self.run(index, samples.initial_states[k], samples.start_times[k],
                                 samples.end_times[k], seed)
        if reporter is not None:
            reporter.judging()
        success, values, judge_error = _judge(judge, record, names, seed, self.options, watch)
        if reporter is not None:
            reporter.finished()
        return record, error or judge_error, success, values


def _judge(judge: Judge, record: RunRecord, names: tuple[str, ...], seed: int,
           options: MonteCarloOptions, watch: InterruptWatch):
    """(success, metrics or None, SampleError or None) of one record.

    A KeyboardInterrupt is the user's (re-raised) if a signal arrived during the call, else the
    judge's own fault; a judge that returns after kill_after_s is an overrun error.
    """
    signals, start = watch.count, time.perf_counter()
    try:
        verdict = judge(record)
        values = np.asarray(verdict.metrics, dtype=float).reshape(-1)
        if values.size != len(names):
            raise DimensionError(f"the judge returned {values.size} metrics for its "
                                 f"metric_names {names}")
    except KeyboardInterrupt as raised:
        if watch.count != signals:
            raise  # Ctrl-C (or a signal handled like it) while judging: stop the batch
        return False, None, SampleError(
            record.index, seed, STAGE_JUDGE, type(raised).__name__,
            f"{describe(judge)} raised {type(raised).__name__} itself, no signal arrived: "
            f"{_first_line(raised)}")
    except (Exception, SystemExit) as raised:
        return False, None, SampleError(record.index, seed, STAGE_JUDGE, type(raised).__name__,
                                        f"{describe(judge)}: {_first_line(raised)}")
    elapsed = time.perf_counter() - start
    if elapsed > kill_after_s(options):
        return False, values, overrun_error(record.index, seed, STAGE_JUDGE, elapsed, options,
                                            f" ({describe(judge)})")
    return bool(verdict.success), values, None


_sessions = threading.local()


def remember_session(key: str, session: SimulationSession) -> None:
    """Make ``session`` the one :func:`simulate_chunk` reuses for ``key`` in this thread."""
    _sessions.key, _sessions.session = key, session


def cached_session(key: str | None, factory: ClosedLoopFactory,
                   options: MonteCarloOptions) -> SimulationSession:
    """The session remembered for ``key`` in this thread, else a new one (remembered)."""
    if key is not None and getattr(_sessions, "key", None) == key:
        return _sessions.session
    session = SimulationSession(factory, options)
    if key is not None:
        remember_session(key, session)
    return session


def simulate_chunk(factory: ClosedLoopFactory, judge: Judge, samples: MonteCarloSamples,
                   options: MonteCarloOptions, first_index: int = 0,
                   session_key: str | None = None) -> ChunkResult:
    """The unit of work: run ``samples`` (indices from ``first_index``) on one Simulator.

    Parameters
    ----------
    factory, judge : picklable
        ``factory.build()`` gives the ClosedLoop; ``judge(record)`` the Verdict.
    samples : MonteCarloSamples
    options : MonteCarloOptions
    first_index : int
        Global index of ``samples``' first row (records and errors carry it).
    session_key : str, optional
        A key unique to (factory, options), e.g. one per batch: a worker thread
        that already built the session for this key reuses it instead of
        building the closed loop again.

    Raises
    ------
    ClosedLoopBuildError
        If ``factory.build()`` fails; errors of single samples are records.
    """
    session = cached_session(session_key, factory, options)
    return session.run_chunk(judge, samples, first_index)
