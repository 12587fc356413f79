"""The inputs of a Monte-Carlo batch, validated: its samples and its options.

:class:`MonteCarloSamples` refuses, naming the sample index, every sample that
would make a run spin or crash inside Drake: a NaN or infinite initial state
(``AdvanceTo`` then never returns and ignores SIGINT), a NaN start time (Drake
raises ``SystemExit``), an infinite end time, an end time not after its start,
and times so large that double precision cannot resolve an integration step
(at t = 1e150 a step of 0.1 s does not change t).

:class:`MonteCarloOptions` holds the SimulatorConfig of every run and the run
budget that keeps one run from stalling a batch:

- ``state_bound``: a run whose state leaves |x|_inf <= state_bound, or becomes
  NaN or inf, is stopped (verdict "failure": it diverged). Error-controlled
  integration of a diverging state takes ever smaller steps (x' = x needs
  3e4 steps to reach 5e8 and ~1e17 to reach 5e21), so an unbounded run stalls;
- ``run_wall_budget_s``: a run still going after this wall-clock time is
  stopped (verdict "error", stage "budget"); a worker process stuck inside one
  integration step (a NaN derivative makes Drake's error control loop for ever
  without returning to Python) is killed shortly after, and the sample is
  recorded the same way.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.analysis import GetIntegrationSchemes, SimulatorConfig

from systems.errors import DimensionError, ParameterError, ParameterTypeError
from systems.validation import integer, one_of, positive_integer, positive_real, real_array

START_METHODS = ("fork", "forkserver", "spawn")
"""The worker start methods; the default is "forkserver", never "fork" (see
MonteCarloOptions.start_method)."""
INTEGRATION_SCHEMES = tuple(GetIntegrationSchemes())

MAX_ABS_TIME = 1e6
"""Largest |t| of a run, in seconds: there double precision resolves 1.2e-10 s."""

SEED_LIMIT = 2**63
"""Seeds are integers in [0, SEED_LIMIT)."""


@dataclass(frozen=True, eq=False)
class MonteCarloSamples:
    """Run i starts at (start_times[i], initial_states[i]) and ends at end_times[i].

    Attributes
    ----------
    initial_states : ndarray (N, n)
        Finite.
    start_times, end_times : ndarray (N,)
        Finite, |t| <= MAX_ABS_TIME, end_times[i] > start_times[i].
    seeds : ndarray (N,) of int64
        Integers in [0, 2^63): the seed of the run's random sources.
    """

    initial_states: np.ndarray
    start_times: np.ndarray
    end_times: np.ndarray
    seeds: np.ndarray

    def __post_init__(self):
        x = _states(self.initial_states)
        count = x.shape[0]
        starts = _times(self.start_times, count, "start_times")
        ends = _times(self.end_times, count, "end_times")
        late = np.flatnonzero(~(ends > starts))
        if late.size:
            i = int(late[0])
            raise ParameterError(
                f"MonteCarloSamples: sample {i} ends at {ends[i]} but starts at {starts[i]}; "
                f"every end time must be after its start time ({late.size} samples are not)")
        set_ = object.__setattr__
        set_(self, "initial_states", x)
        set_(self, "start_times", starts)
        set_(self, "end_times", ends)
        set_(self, "seeds", _seeds(self.seeds, count))

    def __len__(self) -> int:
        return int(self.initial_states.shape[0])

    @property
    def num_states(self) -> int:
        return int(self.initial_states.shape[1])

    def take(self, start: int, stop: int) -> MonteCarloSamples:
        """Samples start..stop-1 (already validated, so not checked again)."""
        part = slice(start, stop)
        taken = object.__new__(MonteCarloSamples)
        for name in ("initial_states", "start_times", "end_times", "seeds"):
            object.__setattr__(taken, name, getattr(self, name)[part])
        return taken


def _states(value) -> np.ndarray:
    x = real_array(value, "MonteCarloSamples.initial_states",
                   "give an (N, n) array of numbers, not strings")
    if x.ndim == 1:
        x = x[None, :]
    if x.ndim != 2 or x.shape[1] == 0:
        raise DimensionError(f"MonteCarloSamples.initial_states must be (N, n) with n >= 1, got "
                             f"shape {x.shape}")
    bad = np.flatnonzero(~np.all(np.isfinite(x), axis=1))
    if bad.size:
        i = int(bad[0])
        raise ParameterError(
            f"MonteCarloSamples: sample {i} has the initial state {x[i].tolist()}, which is not "
            f"finite ({bad.size} samples are not); every initial state must be finite")
    return x


def _times(value, count: int, name: str) -> np.ndarray:
    t = real_array(value, f"MonteCarloSamples.{name}", "give (N,) numbers, not strings") \
        .reshape(-1)
    if t.size != count:
        raise DimensionError(f"MonteCarloSamples.{name} has {t.size} entries, initial_states has "
                             f"{count} rows")
    bad = np.flatnonzero(~(np.abs(t) <= MAX_ABS_TIME))
    if bad.size:
        i = int(bad[0])
        raise ParameterError(
            f"MonteCarloSamples.{name}[{i}] (sample {i}) is {t[i]}; times must be finite with "
            f"|t| <= {MAX_ABS_TIME:g} s, where double precision still resolves an integration "
            "step: shift the time origin")
    return t


def _seeds(value, count: int) -> np.ndarray:
    raw = np.asarray(value)
    if raw.dtype.kind == "f":
        if not np.all(np.isfinite(raw)) or np.any(raw != np.floor(raw)):
            raise ParameterTypeError("MonteCarloSamples.seeds must be integers, got "
                                     f"{raw.reshape(-1)[:5].tolist()}...")
    elif raw.dtype.kind not in "iu":
        raise ParameterTypeError(f"MonteCarloSamples.seeds must be integers, got dtype "
                                 f"{raw.dtype}")
    seeds = raw.reshape(-1)
    if seeds.size != count:
        raise DimensionError(f"MonteCarloSamples.seeds has {seeds.size} entries, initial_states "
                             f"has {count} rows")
    bad = np.flatnonzero(~((seeds >= 0) & (seeds < float(SEED_LIMIT))))
    if bad.size:
        i = int(bad[0])
        raise ParameterError(f"MonteCarloSamples.seeds[{i}] (sample {i}) is {seeds[i]}; seeds "
                             f"must lie in [0, 2^63)")
    return seeds.astype(np.int64)


@dataclass(frozen=True)
class MonteCarloOptions:
    """Options of :func:`diagrams.monte_carlo.runner.run_monte_carlo`.

    Attributes
    ----------
    workers : int
        Worker processes (>= 1). More than the CPU count is clamped to it, with
        a log line; the result's ``workers`` says how many ran. Every run is in
        a worker process, also for 1, so that a run stuck inside Drake can be
        killed (pass ``executor=InProcessExecutor()`` to run in this process).
    chunk_size : int
        Runs per unit of work (progress is reported per chunk).
    start_method : str
        multiprocessing start method of the worker processes. "forkserver"
        (the default): each worker is forked from a single-threaded server
        process that has already imported Drake and the worker's code, never
        from this process, which may run Drake, numba, BLAS or Dask threads (a
        fork of a multi-threaded process can deadlock the child); factory and
        judge must pickle, and each worker builds the loop itself. "spawn":
        the same from a fresh interpreter per worker (slower to start). "fork"
        (an explicit choice only: safe only while this process runs no other
        thread): the workers inherit the parent's built closed loop, so the
        factory and judge need not pickle. Under "forkserver" and "spawn" a
        script's main module is imported again in the workers: guard its
        top-level code with ``if __name__ == "__main__":``.
    integration_scheme, accuracy, max_step_size : str, float, float
        The SimulatorConfig of every run (error-controlled).
    keep_trajectories : int
        Keep the full RunRecord (logged signals) of the first k samples.
    state_bound : float
        Stop a run whose state leaves |x|_inf <= state_bound (inf: no bound;
        NaN or inf states always stop a run).
    run_wall_budget_s : float
        Wall-clock budget of one run, in seconds (inf: none).
    """

    workers: int = 1
    chunk_size: int = 50
    start_method: str = "forkserver"
    integration_scheme: str = "runge_kutta3"
    accuracy: float = 1e-4
    max_step_size: float = 0.1
    keep_trajectories: int = 0
    state_bound: float = 1e9
    run_wall_budget_s: float = 60.0

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "workers", positive_integer(self.workers, "MonteCarloOptions.workers"))
        set_(self, "chunk_size", positive_integer(self.chunk_size, "MonteCarloOptions.chunk_size"))
        one_of(self.start_method, "MonteCarloOptions.start_method", START_METHODS)
        one_of(self.integration_scheme, "MonteCarloOptions.integration_scheme",
               INTEGRATION_SCHEMES)
        set_(self, "accuracy", positive_real(self.accuracy, "MonteCarloOptions.accuracy"))
        set_(self, "max_step_size",
             positive_real(self.max_step_size, "MonteCarloOptions.max_step_size"))
        set_(self, "keep_trajectories",
             integer(self.keep_trajectories, "MonteCarloOptions.keep_trajectories", lower=0))
        set_(self, "state_bound", positive_real(self.state_bound, "MonteCarloOptions.state_bound",
                                                allow_inf=True))
        set_(self, "run_wall_budget_s",
             positive_real(self.run_wall_budget_s, "MonteCarloOptions.run_wall_budget_s",
                           allow_inf=True))

    def simulator_config(self) -> SimulatorConfig:
        return SimulatorConfig(integration_scheme=self.integration_scheme,
                               accuracy=self.accuracy, max_step_size=self.max_step_size,
                               use_error_control=True)
