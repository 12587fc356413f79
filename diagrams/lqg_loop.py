"""The noisy closed loop of output feedback: plant, seeded noise, measurement, estimator, tracker.

::

    w ~ N(0, W / delta) held ──► plant x' = f(x, u) + w ──► x ──► C x + v = y ──► controller ──► u
                                                                    ▲
                                       v ~ N(0, V / delta) or N(0, V) held on T_s

The controller is the LQG tracker's (``estimator="kalman"``), the tracker fed the raw
measurement (``"raw"``: x_ref + C^+ (y - C x_ref), sampled and held when the measurement
is sampled) or the tracker fed the true state (``"exact"``: full-state LQR under the same
process noise). The process-noise source is added first, the measurement noise second, so
that one seed draws the same w in all three loops (``SetRandomContext`` seeds the sources
in the order they were added). :class:`LqgClosedLoop` sets x̂(t) = x_ref(t) (the filter's
prior mean: ``KalmanFilterOptions.initial_estimate`` at t0) whenever the runner sets the
initial state, so each run starts from the filter's prior.

``lqg_samples`` draws initial states x0 ~ N(x̂(t0), P0) and noise seeds (reproducible);
``estimation_errors``, ``estimation_error_series`` (errors with the predicted 3-sigma band,
for a figure) and ``lqg_nees_band`` read the kept runs of a Monte-Carlo result;
``LqgJudge`` adds the estimation metrics to the tracking verdict; ``run_lqg_monte_carlo`` does
it all in one call (loop, runner, errors with their band, NEES).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.framework import Context, DiagramBuilder, System
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    LogVectorOutput,
    ZeroOrderHold,
)

from diagrams.closed_loop import ClosedLoop
from diagrams.monte_carlo.inputs import MonteCarloOptions, MonteCarloSamples
from diagrams.monte_carlo.records import STATE_SIGNAL, RunRecord, Verdict
from diagrams.monte_carlo.result import MonteCarloResult
from diagrams.monte_carlo.runner import run_monte_carlo
from diagrams.noise import add_gaussian_noise, square_root
from diagrams.tracking_judge import TrackingJudge
from systems.errors import ParameterError
from systems.estimation import ESTIMATE_PORT, LqgTracker, NeesBand, nees, nees_band, set_estimate
from systems.plants.plant import Plant
from systems.validation import instance_of, one_of, positive_integer, positive_real

LOOP_ESTIMATORS = ("kalman", "raw", "exact")
ESTIMATE_SIGNAL = "estimate"
MEASUREMENT_SIGNAL = "measurement"
ESTIMATION_METRICS = ("rms_estimation_error", "max_estimation_error", "mean_nees")


@dataclass(eq=False)
class LqgClosedLoop(ClosedLoop):
    """A :class:`~diagrams.closed_loop.ClosedLoop` whose estimator starts from its prior.

    Attributes
    ----------
    estimator : System or None
        The filter inside the controller ("kalman"), else None.
    lqg : LqgTracker or None
    """

    estimator: System | None = None
    lqg: LqgTracker | None = field(default=None)

    def set_state(self, root_context: Context, x) -> None:
        """Set x (the plant) and, for the Kalman filter, x̂ = its prior mean at the context's time
        (x̂(t0) at t0, x_ref(t) at a later start)."""
        super().set_state(root_context, x)
        if self.estimator is None:
            return
        t = root_context.get_time()
        kalman = self.lqg.kalman
        prior = kalman.initial_estimate if t <= kalman.t0 else self.lqg.tracker.x_ref.value(
            min(t, kalman.t_f)).reshape(-1)
        set_estimate(self.estimator, root_context, prior)


def build_lqg_closed_loop(plant: Plant, lqg: LqgTracker, estimator: str = "kalman",
                          process_noise: bool = True, measurement_noise: bool = True,
                          log_input: bool = True, log_estimate: bool = True,
                          allow_identity_mismatch: bool = False,
                          log_measurement: bool = False) -> LqgClosedLoop:
    """The noisy closed loop (module docstring) with loggers of x, u and x̂.

    Parameters
    ----------
    plant : Plant
    lqg : LqgTracker
    estimator : str
        "kalman", "raw" or "exact" (:data:`LOOP_ESTIMATORS`).
    process_noise, measurement_noise : bool
        Switch each noise source off (a zero signal) for a noiseless comparison.
    log_input, log_estimate : bool
        Log u, and x̂ (signal "estimate"; for "exact" x̂ = x).
    allow_identity_mismatch : bool
        Drive a plant other than the design's (a robustness study).
    log_measurement : bool
        Log y as the controller receives it (signal "measurement"; not for "exact").

    Raises
    ------
    DimensionError, IdentityMismatchError
        A design for another plant.
    """
    instance_of(lqg, "build_lqg_closed_loop lqg", LqgTracker)
    one_of(estimator, "build_lqg_closed_loop estimator", LOOP_ESTIMATORS)
    lqg.tracker.check_plant(plant, allow_identity_mismatch)
    lqg.measurement.check_plant(plant)
    builder = DiagramBuilder()
    drake_plant = builder.AddSystem(plant.disturbed_drake_system())
    drake_plant.set_name("plant")
    w = _noise(builder, lqg.process_noise.simulated_covariance(), lqg.process_noise.interval,
               "process_noise", process_noise)
    builder.Connect(w.get_output_port(0), drake_plant.GetInputPort("w"))
    x_port = drake_plant.GetOutputPort("x")
    if estimator == "exact":
        controller = builder.AddSystem(lqg.tracker.controller_system())
        builder.Connect(x_port, controller.GetInputPort("x"))
        estimate_port, measurement_port, filter_system = x_port, None, None
    else:
        measurement_port = _measurement(builder, lqg, x_port, measurement_noise,
                                        hold=estimator == "raw")
        controller = builder.AddSystem(lqg.controller_system(plant, estimator))
        builder.Connect(measurement_port, controller.GetInputPort("y"))
        estimate_port = controller.GetOutputPort(ESTIMATE_PORT)
        filter_system = controller.GetSubsystemByName("estimator") if estimator == "kalman" \
            else None
    controller.set_name("controller")
    control = controller.GetOutputPort("u")
    builder.Connect(control, drake_plant.GetInputPort("u"))
    state_logger = LogVectorOutput(x_port, builder)
    state_logger.set_name("state_logger")
    input_logger = LogVectorOutput(control, builder) if log_input else None
    extra = {}
    if log_estimate:
        extra[ESTIMATE_SIGNAL] = LogVectorOutput(estimate_port, builder)
    if log_measurement and measurement_port is not None:
        extra[MEASUREMENT_SIGNAL] = LogVectorOutput(measurement_port, builder)
    diagram = builder.Build()
    diagram.set_name(f"{plant.name}_lqg_loop_{estimator}")
    return LqgClosedLoop(diagram=diagram, plant=drake_plant, controller=controller,
                         state_logger=state_logger, input_logger=input_logger,
                         disturbance=w, extra_loggers=extra, has_random_sources=True,
                         estimator=filter_system, lqg=lqg)


def _noise(builder: DiagramBuilder, covariance: np.ndarray, interval: float, name: str,
           enabled: bool) -> System:
    if enabled and np.any(square_root(covariance)):
        return add_gaussian_noise(builder, covariance, interval, name)
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(covariance.shape[0])))
    zero.set_name(name)
    return zero


def _measurement(builder: DiagramBuilder, lqg: LqgTracker, x_port, enabled: bool, hold: bool):
    """y = h(x) + v; held on T_s for the raw baseline when the measurement is sampled."""
    model = lqg.measurement
    interval = model.sample_period if model.sampled else model.noise_interval
    v = _noise(builder, model.simulated_covariance(), interval, "measurement_noise", enabled)
    output = builder.AddSystem(model.drake_system())
    output.set_name("h")
    y = builder.AddSystem(Adder(2, model.num_outputs))
    y.set_name("measurement")
    builder.Connect(x_port, output.get_input_port(0))
    builder.Connect(output.get_output_port(0), y.get_input_port(0))
    builder.Connect(v.get_output_port(0), y.get_input_port(1))
    if not (hold and model.sampled):
        return y.get_output_port(0)
    sampler = builder.AddSystem(ZeroOrderHold(model.sample_period, model.num_outputs,
                                              float(np.mod(lqg.kalman.t0, model.sample_period))))
    sampler.set_name("sampler")
    builder.Connect(y.get_output_port(0), sampler.get_input_port())
    return sampler.get_output_port()


@dataclass(frozen=True, eq=False)
class LqgClosedLoopFactory:
    """Picklable recipe of :func:`build_lqg_closed_loop`; each worker calls ``build()``."""

    plant: Plant
    lqg: LqgTracker
    estimator: str = "kalman"
    process_noise: bool = True
    measurement_noise: bool = True
    log_input: bool = True
    log_estimate: bool = True
    allow_identity_mismatch: bool = False
    log_measurement: bool = False

    def __post_init__(self):
        instance_of(self.lqg, "LqgClosedLoopFactory.lqg", LqgTracker)
        one_of(self.estimator, "LqgClosedLoopFactory.estimator", LOOP_ESTIMATORS)
        self.lqg.tracker.check_plant(self.plant, self.allow_identity_mismatch)

    def build(self) -> LqgClosedLoop:
        """The closed loop (called in each worker process)."""
        return build_lqg_closed_loop(self.plant, self.lqg, self.estimator, self.process_noise,
                                     self.measurement_noise, self.log_input, self.log_estimate,
                                     self.allow_identity_mismatch, self.log_measurement)


def lqg_samples(lqg: LqgTracker, count: int, rng: np.random.Generator,
                end_time: float) -> MonteCarloSamples:
    """``count`` runs from t0 to ``end_time``: x0 = x̂(t0) + P0^(1/2) z, z ~ N(0, I), and one
    noise seed each, all from ``rng`` (states first, then seeds)."""
    instance_of(lqg, "lqg_samples lqg", LqgTracker)
    instance_of(rng, "lqg_samples rng", np.random.Generator)
    count = positive_integer(count, "lqg_samples count")
    kalman = lqg.kalman
    end_time = positive_real(end_time - kalman.t0, "lqg_samples end_time - t0") + kalman.t0
    z = rng.standard_normal((count, kalman.num_states))
    states = kalman.initial_estimate + z @ square_root(kalman.P0).T
    seeds = rng.integers(0, 2**62, size=count)
    return MonteCarloSamples(states, np.full(count, kalman.t0), np.full(count, end_time), seeds)


def estimation_errors(records, times) -> np.ndarray:
    """e = x - x̂ of each record at ``times`` (N, n, K), interpolated on the logged steps.

    Raises
    ------
    ParameterError
        A record without the "estimate" signal (build with ``log_estimate=True``).
    """
    times = np.asarray(times, dtype=float).reshape(-1)
    errors = []
    for record in records:
        if ESTIMATE_SIGNAL not in record.signals:
            raise ParameterError("estimation_errors: a record has no 'estimate' signal; build "
                                 "the loop with log_estimate=True and keep the trajectories")
        x, x_hat = record.signals[STATE_SIGNAL], record.signals[ESTIMATE_SIGNAL]
        if x.times.size == 0 or record.failure:
            raise ParameterError(f"estimation_errors: run {record.index} did not finish "
                                 f"({record.failure or 'no logged step'}); pass finished runs")
        gap = x.values - x_hat.values
        errors.append(np.array([np.interp(times, x.times, row) for row in gap]))
    return np.array(errors)


@dataclass(frozen=True)
class EstimationErrorSeries:
    """Estimation errors of runs on a time grid, with the filter's predicted band.

    Attributes
    ----------
    times : ndarray (K,)
    errors : ndarray (N, n, K)
        x - x̂ of each run.
    three_sigma : ndarray (n, K)
        3 sqrt(diag P(t)): about 99.7 % of a consistent filter's errors lie inside.
    """

    times: np.ndarray
    errors: np.ndarray
    three_sigma: np.ndarray

    @property
    def fraction_inside(self) -> float:
        """Fraction of the error samples (runs x states x times) inside +-3 sigma."""
        return float(np.mean(np.abs(self.errors) <= self.three_sigma[None]))


def estimation_error_series(records, lqg: LqgTracker, times) -> EstimationErrorSeries:
    """What the estimation-error figure draws: e(t) of each run and the predicted 3-sigma band."""
    times = np.asarray(times, dtype=float).reshape(-1)
    return EstimationErrorSeries(times, estimation_errors(records, times),
                                 lqg.kalman.three_sigma(times))


def lqg_nees_band(records, lqg: LqgTracker, times, probability: float = 0.95) -> NeesBand:
    """The average NEES of the runs at ``times`` against the filter's predicted covariance."""
    covariances = np.array([lqg.kalman.covariance(t) for t in np.asarray(times).reshape(-1)])
    return nees_band(times, estimation_errors(records, times), covariances, probability)


@dataclass(frozen=True, eq=False)
class LqgJudge:
    """The tracking verdict of :class:`TrackingJudge` plus the estimation metrics.

    Metrics: ``tracking.metric_names`` then :data:`ESTIMATION_METRICS`: the RMS and max over
    the logged steps of |x - x̂|_2, and the mean over the steps of the NEES against
    ``lqg.kalman.covariance(t)`` (n for a consistent filter). NaN without the estimate.
    """

    tracking: TrackingJudge
    lqg: LqgTracker
    metric_names: tuple[str, ...] = ()

    def __post_init__(self):
        instance_of(self.tracking, "LqgJudge.tracking", TrackingJudge)
        instance_of(self.lqg, "LqgJudge.lqg", LqgTracker)
        object.__setattr__(self, "metric_names",
                           tuple(self.tracking.metric_names) + ESTIMATION_METRICS)

    def __call__(self, record: RunRecord) -> Verdict:
        verdict = self.tracking(record)
        extra = (float("nan"),) * len(ESTIMATION_METRICS)
        if ESTIMATE_SIGNAL in record.signals and record.signals[STATE_SIGNAL].times.size:
            x = record.signals[STATE_SIGNAL]
            gap = x.values - record.signals[ESTIMATE_SIGNAL].values
            norms = np.linalg.norm(gap, axis=0)
            covariances = np.array([self.lqg.kalman.covariance(t) for t in x.times])
            eps = nees(gap[None], covariances)[0]
            extra = (float(np.sqrt(np.mean(norms ** 2))), float(np.max(norms)),
                     float(np.mean(eps)))
        return Verdict(success=verdict.success, metrics=tuple(verdict.metrics) + extra)


@dataclass(frozen=True, eq=False)
class LqgMonteCarlo:
    """What :func:`run_lqg_monte_carlo` returns.

    Attributes
    ----------
    result : MonteCarloResult
        Every run kept (``trajectories``), judged by the judge given.
    errors : EstimationErrorSeries or None
        x - x̂ of the finished runs on ``times`` with the predicted 3-sigma band (None for the
        "exact" loop or when no run finished).
    nees : NeesBand or None
        Their average NEES and its chi-square band (meaningful when the initial states were
        drawn from the filter's prior, :func:`lqg_samples`).
    """

    result: MonteCarloResult
    errors: EstimationErrorSeries | None
    nees: NeesBand | None


def run_lqg_monte_carlo(plant: Plant, lqg: LqgTracker, samples: MonteCarloSamples,
                        estimator: str = "kalman", judge=None,
                        options: MonteCarloOptions | None = None, times=None, progress=None,
                        executor=None) -> LqgMonteCarlo:
    """One call: the noisy closed loop of ``estimator`` through the Monte-Carlo runner.

    Parameters
    ----------
    plant : Plant
    lqg : LqgTracker
        From :func:`~systems.estimation.design_lqg_tracker` or
        :func:`~systems.estimation.lqg_from_tracker`.
    samples : MonteCarloSamples
        Initial states, times and noise seeds (:func:`lqg_samples`, or any, e.g.
        ``samples_around_reference``: the same seeds give the same noise in every loop).
    estimator : str
        "kalman", "raw" or "exact".
    judge : callable, optional
        Default ``LqgJudge(TrackingJudge.for_tracker(lqg.tracker, 0.1), lqg)``.
    options : MonteCarloOptions, optional
        ``keep_trajectories`` is raised to the number of samples (the errors need them).
    times : array_like, optional
        Where the errors and the NEES are evaluated; default 200 times over the runs' span.
    progress, executor
        As for :func:`~diagrams.monte_carlo.run_monte_carlo`.
    """
    instance_of(samples, "run_lqg_monte_carlo samples", MonteCarloSamples)
    judge = judge if judge is not None else LqgJudge(TrackingJudge.for_tracker(lqg.tracker, 0.1),
                                                     lqg)
    options = options if options is not None else MonteCarloOptions()
    options = dataclasses.replace(options, keep_trajectories=max(options.keep_trajectories,
                                                                 len(samples)))
    result = run_monte_carlo(LqgClosedLoopFactory(plant, lqg, estimator), judge, samples, options,
                             progress, f"{plant.name} LQG {estimator}", executor)
    if times is None:
        times = np.linspace(float(np.max(samples.start_times)),
                            float(np.min(samples.end_times)), 200)
    finished = [record for record in result.trajectories if not record.failure]
    if estimator == "exact" or not finished:
        return LqgMonteCarlo(result, None, None)
    return LqgMonteCarlo(result, estimation_error_series(finished, lqg, times),
                         lqg_nees_band(finished, lqg, times))


__all__ = ["ESTIMATE_SIGNAL", "ESTIMATION_METRICS", "LOOP_ESTIMATORS", "MEASUREMENT_SIGNAL",
           "EstimationErrorSeries", "LqgClosedLoop", "LqgClosedLoopFactory", "LqgJudge",
           "LqgMonteCarlo", "build_lqg_closed_loop", "estimation_error_series",
           "estimation_errors", "lqg_nees_band", "lqg_samples", "run_lqg_monte_carlo"]
