"""A worst-case disturbance searched for one closed loop, within the bound |w_i| <= W_i.

The adversary is piecewise constant: w(t) = v_j on segment j, each segment a
whole number of hold intervals (the controller's sampling time tau), each v_j
in the box [-W, W]. :class:`ScheduledDisturbance` is a
:class:`~diagrams.disturbance.BoundedDisturbance` whose values are chosen
instead of drawn, so every closed-loop builder that takes a disturbance
(``TrackingClosedLoopFactory``, ``AbcdClosedLoopFactory``, ...) builds the same
diagram as for the uniform and vertex classes, with this source in place of
the random one: a Python LeafSystem whose discrete state holds w, updated at
t = k tau like the lookup controller and the random sources (runs should start
at a multiple of tau), so w changes exactly where the integrator stops.

:func:`search_worst_disturbance` maximizes an ``objective(record) -> float``
(larger is worse, e.g. how far the state left its tube) over the values by a
seeded gradient-free search, reusing one Simulator for every evaluation:

1. candidates: w = 0, every constant vertex of the box (at most
   ``MAX_CONSTANT_VERTICES``, a seeded choice beyond), ``random_starts``
   random vertex sequences;
2. coordinate ascent from the best: flip one component of one segment to the
   opposite vertex, keep the flip if the objective grows, sweep in a seeded
   order until a sweep changes nothing;
3. refine: halve every segment (while it spans more than one hold interval)
   and ascend again, ``refinements`` times;

stopping when ``max_evaluations`` simulations are spent. Vertices only: for a
growth-bounded system the worst reachable set is spanned by bang-bang w
(the growth bound's W tau term), and the search space stays finite. The
result is a lower bound on the true worst case: an unfound worse w may exist.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem, System

from diagrams.disturbance import BoundedDisturbance
from diagrams.monte_carlo.inputs import MonteCarloOptions
from diagrams.monte_carlo.records import RunRecord
from diagrams.monte_carlo.session import SimulationSession
from systems.errors import DimensionError, ParameterError, ParameterTypeError
from systems.validation import finite_array, instance_of, integer, positive_integer, real

MAX_CONSTANT_VERTICES = 16
"""Constant vertex candidates tried at most (2^k for k disturbed components up to 4)."""

IMPROVEMENT = 1e-12
"""A flip is kept when it raises the objective by more than this (relative to 1 + |J|)."""

Objective = Callable[[RunRecord], float]


@dataclass(frozen=True, eq=False)
class ScheduledDisturbance(BoundedDisturbance):
    """A bounded disturbance whose piecewise-constant values are set by the caller.

    ``kind`` is "scheduled". The source system (``add_to``) starts at w = 0;
    :meth:`ScheduleSource.set_schedule` sets the values between runs.
    """

    kind: str = "scheduled"

    def __post_init__(self):
        bound = finite_array(self.bound, "ScheduledDisturbance.bound", (None,))
        if np.any(bound < 0):
            raise ParameterError(f"ScheduledDisturbance.bound must be >= 0, got {bound.tolist()}")
        object.__setattr__(self, "bound", bound)
        object.__setattr__(self, "hold_interval", real(
            self.hold_interval, "ScheduledDisturbance.hold_interval", lower=0.0))
        if not self.hold_interval > 0:
            raise ParameterError("ScheduledDisturbance.hold_interval must be > 0, got "
                                 f"{self.hold_interval}; use the controller's sampling time")
        if self.kind != "scheduled":
            raise ParameterError(f"ScheduledDisturbance.kind is 'scheduled', got {self.kind!r}")

    def add_to(self, builder: DiagramBuilder) -> System:
        source = builder.AddSystem(ScheduleSource(self.bound, self.hold_interval))
        source.set_name("disturbance")
        return source


class ScheduleSource(LeafSystem):
    """w = values[j] from the update at t = k hold, j = floor((t - start) / hold) // steps."""

    def __init__(self, bound: np.ndarray, hold_interval: float):
        super().__init__()
        self._bound = np.asarray(bound, dtype=float)
        self._hold = float(hold_interval)
        self._values = np.zeros((1, self._bound.size))
        self._steps, self._start = 1, 0.0
        self._w = self.DeclareDiscreteState(self._bound.size)
        self.DeclarePeriodicDiscreteUpdateEvent(self._hold, 0.0, self._update)
        self.DeclareInitializationDiscreteUpdateEvent(self._update)
        self.DeclareVectorOutputPort("w", self._bound.size, self._output,
                                     prerequisites_of_calc={self.xd_ticket()})

    def set_schedule(self, values, steps_per_segment: int, start_time: float = 0.0) -> None:
        """Segment j holds ``values[j]`` for ``steps_per_segment`` hold intervals from start.

        Raises ParameterError if a value leaves [-W, W] (the adversary's bound).
        """
        values = finite_array(values, "ScheduleSource.values", (None, self._bound.size))
        slack = 1e-12 * (1.0 + self._bound)
        if np.any(np.abs(values) > self._bound + slack):
            raise ParameterError(f"ScheduleSource: values must lie in [-W, W] with W = "
                                 f"{self._bound.tolist()}; got up to "
                                 f"{np.abs(values).max(axis=0).tolist()}")
        self._values = np.clip(values, -self._bound, self._bound)
        self._steps = positive_integer(steps_per_segment, "ScheduleSource.steps_per_segment")
        self._start = real(start_time, "ScheduleSource.start_time")

    def _update(self, context, discrete_state):
        k = int(np.floor((context.get_time() - self._start) / self._hold + 1e-9))
        j = min(max(k, 0) // self._steps, self._values.shape[0] - 1)
        discrete_state.get_mutable_vector(self._w).SetFromVector(self._values[j])

    def _output(self, context, output: BasicVector):
        output.SetFromVector(context.get_discrete_state(self._w).get_value())


@dataclass(frozen=True)
class WorstCaseOptions:
    """Attributes
    ----------
    segments : int
        Constant pieces over the horizon at the first resolution.
    refinements : int
        Times every piece is halved after an ascent (while longer than one hold).
    random_starts : int
        Random vertex sequences among the first candidates.
    max_evaluations : int
        Closed-loop simulations at most (the w = 0 and constant candidates included).
    """

    segments: int = 8
    refinements: int = 2
    random_starts: int = 6
    max_evaluations: int = 120

    def __post_init__(self):
        for name in ("segments", "max_evaluations"):
            object.__setattr__(self, name, positive_integer(getattr(self, name),
                                                            f"WorstCaseOptions.{name}"))
        for name in ("refinements", "random_starts"):
            object.__setattr__(self, name, integer(getattr(self, name),
                                                   f"WorstCaseOptions.{name}", lower=0))


@dataclass(frozen=True, eq=False)
class WorstCaseResult:
    """The worst w found, its run and how it was found.

    Attributes
    ----------
    values : ndarray (S, n)
        w on each segment (vertices of [-W, W], or 0).
    steps_per_segment : int
        Hold intervals per segment.
    hold_interval : float
    objective : float
        The objective of ``record``, the largest seen.
    zero_objective : float
        The objective with w = 0 (the undisturbed run, for scale).
    record : RunRecord
        The worst run (signals as the factory logs them).
    history : ndarray (E,)
        Objective of every evaluation, in order (E = evaluations).
    seconds : float
    """

    values: np.ndarray
    steps_per_segment: int
    hold_interval: float
    objective: float
    zero_objective: float
    record: RunRecord
    history: np.ndarray
    seconds: float

    @property
    def evaluations(self) -> int:
        return int(self.history.size)

    def w(self, t, start_time: float = 0.0) -> np.ndarray:
        """w at times t (K,) after ``start_time``: (K, n)."""
        k = np.floor((np.asarray(t, dtype=float) - start_time) / self.hold_interval + 1e-9)
        j = np.clip(np.maximum(k, 0).astype(np.int64) // self.steps_per_segment, 0,
                    self.values.shape[0] - 1)
        return self.values[j]


def search_worst_disturbance(factory, bound, hold_interval: float, objective: Objective,
                             initial_state, start_time: float, end_time: float,
                             rng: np.random.Generator, options: WorstCaseOptions | None = None,
                             simulation: MonteCarloOptions | None = None) -> WorstCaseResult:
    """The worst piecewise-constant w found for one run (see the module docstring).

    Parameters
    ----------
    factory : dataclass with a ``disturbance`` field and ``build()``
        E.g. ``TrackingClosedLoopFactory`` or ``AbcdClosedLoopFactory``; its
        disturbance is replaced by a :class:`ScheduledDisturbance`.
    bound : array_like (n,)
        W >= 0.
    hold_interval : float
        The length of a hold (the controller's sampling time tau).
    objective : callable
        ``objective(record) -> float``; larger is worse. Must be finite.
    initial_state : array_like (n,)
    start_time, end_time : float
        The run; segments tile [start_time, end_time].
    rng : numpy.random.Generator
        Every random choice (vertex sequences, sweep orders).
    options : WorstCaseOptions, optional
    simulation : MonteCarloOptions, optional
        The SimulatorConfig and run budget of every evaluation.
    """
    instance_of(rng, "search_worst_disturbance: rng", np.random.Generator)
    options = WorstCaseOptions() if options is None else instance_of(
        options, "search_worst_disturbance: options", WorstCaseOptions)
    simulation = MonteCarloOptions() if simulation is None else instance_of(
        simulation, "search_worst_disturbance: simulation", MonteCarloOptions)
    if not callable(objective):
        raise ParameterTypeError("search_worst_disturbance: objective must be callable "
                                 "(record -> float)")
    source_spec = ScheduledDisturbance(bound, hold_interval)
    if not dataclasses.is_dataclass(factory) or "disturbance" not in {
            f.name for f in dataclasses.fields(factory)}:
        raise ParameterTypeError(f"search_worst_disturbance: the factory "
                                 f"{type(factory).__name__} needs a 'disturbance' dataclass field "
                                 "(TrackingClosedLoopFactory, AbcdClosedLoopFactory)")
    start, end = real(start_time, "start_time"), real(end_time, "end_time")
    if not end > start:
        raise ParameterError(f"search_worst_disturbance: end_time {end} must be after "
                             f"start_time {start}")
    plant = getattr(factory, "plant", None)
    if plant is not None and source_spec.bound.size != plant.n:
        raise DimensionError(f"search_worst_disturbance: the bound has {source_spec.bound.size} "
                             f"entries; {plant.name} has n = {plant.n}")
    session = SimulationSession(dataclasses.replace(factory, disturbance=source_spec), simulation)
    x0 = finite_array(initial_state, "search_worst_disturbance: initial_state",
                      (source_spec.bound.size,))
    search = _Search(session, source_spec, objective, x0, start, end, rng, options)
    return search.run()


class _Search:
    """The three phases of the module docstring over one reused simulation session."""

    def __init__(self, session, spec, objective, x0, start, end, rng, options):
        self.session, self.objective, self.x0 = session, objective, x0
        self.start, self.end, self.rng, self.options = start, end, rng, options
        self.bound, self.hold = spec.bound, spec.hold_interval
        self.active = np.flatnonzero(self.bound > 0)
        self.holds = max(1, int(np.ceil((end - start) / self.hold - 1e-9)))
        self.history: list[float] = []
        self.best: tuple[float, np.ndarray, int, RunRecord] | None = None
        self.source = session.loop.disturbance
        if not isinstance(self.source, ScheduleSource):
            raise ParameterTypeError("search_worst_disturbance: the factory's build() did not use "
                                     "its disturbance (no ScheduleSource in the closed loop)")

    def budget_left(self) -> bool:
        return len(self.history) < self.options.max_evaluations

    def evaluate(self, values: np.ndarray, steps: int) -> float:
        self.source.set_schedule(values, steps, self.start)
        record, error = self.session.run(len(self.history), self.x0, self.start, self.end, 0)
        if error is not None:
            raise RuntimeError(f"search_worst_disturbance: a run failed: {error.describe()}")
        value = float(self.objective(record))
        if not np.isfinite(value):
            raise ParameterError(f"search_worst_disturbance: the objective returned {value}; it "
                                 "must be finite")
        self.history.append(value)
        if self.best is None or value > self.best[0] + IMPROVEMENT * (1 + abs(self.best[0])):
            self.best = (value, values.copy(), steps, record)
        return value

    def run(self) -> WorstCaseResult:
        begin = time.perf_counter()
        steps = max(1, int(np.ceil(self.holds / self.options.segments)))
        zero = self.evaluate(np.zeros((self._count(steps), self.bound.size)), steps)
        for values in self._candidates(steps):
            if not self.budget_left():
                break
            self.evaluate(values, steps)
        for level in range(self.options.refinements + 1):
            self._ascend()
            if level == self.options.refinements or self.best[2] == 1:
                break
            self._refine()
        value, values, steps, record = self.best
        return WorstCaseResult(values, steps, self.hold, value, zero, record,
                               np.array(self.history), time.perf_counter() - begin)

    def _count(self, steps: int) -> int:
        return int(np.ceil(self.holds / steps))

    def _candidates(self, steps: int) -> list[np.ndarray]:
        count, k = self._count(steps), self.active.size
        signs = np.array(np.meshgrid(*[[-1.0, 1.0]] * k, indexing="ij")).reshape(k, -1).T \
            if k else np.zeros((0, 0))
        if signs.shape[0] > MAX_CONSTANT_VERTICES:
            signs = signs[self.rng.choice(signs.shape[0], MAX_CONSTANT_VERTICES, replace=False)]
        out = []
        for sign in signs:
            values = np.zeros((count, self.bound.size))
            values[:, self.active] = sign * self.bound[self.active]
            out.append(values)
        for _ in range(self.options.random_starts if k else 0):
            values = np.zeros((count, self.bound.size))
            values[:, self.active] = self.rng.choice([-1.0, 1.0], size=(count, k)) * \
                self.bound[self.active]
            out.append(values)
        return out

    def _ascend(self) -> None:
        improved = True
        while improved and self.budget_left():
            improved = False
            _, values, steps, _ = self.best
            cells = [(j, int(i)) for j in range(values.shape[0]) for i in self.active]
            for index in self.rng.permutation(len(cells)):
                if not self.budget_left():
                    return
                j, i = cells[index]
                current, values, steps, _ = self.best
                trial = values.copy()
                trial[j, i] = -trial[j, i] if trial[j, i] != 0 else self.bound[i]
                if self.evaluate(trial, steps) > current + IMPROVEMENT * (1 + abs(current)):
                    improved = True

    def _refine(self) -> None:
        value, values, steps, record = self.best
        finer = max(1, steps // 2)
        count = self._count(finer)
        index = np.minimum((np.arange(count) * finer) // steps, values.shape[0] - 1)
        self.best = (value, values[index], finer, record)
