"""The two-stage Kalman filter: time-varying along the reference, Drake's steady state at the goal.

Joined like the two-stage tracker (systems/lqr/tracker.py), but forward in time:

- stage 2 (t0 <= t < t_f): the filter Riccati equation integrated forward from
  P(t0) = P0 on the linearization along the reference (systems/estimation/covariance.py),
  gain L(t) = P(t) C^T V^{-1} (continuous) or M_k at the samples t_k < t_f (sampled);
- stage 1 (t >= t_f): Drake's steady-state Kalman filter at the goal,
  ``SteadyStateKalmanFilter(A_f, C, W, V)`` (continuous) or
  ``DiscreteTimeSteadyStateKalmanFilter(e^{A_f T_s}, C, W_d, V)`` (sampled; Drake's
  predictor gain L_d = A_d M_inf gives the update gain M_inf = A_d^{-1} L_d).

The estimate x̂ obeys the nonlinear model, corrected by the innovation (an extended
Kalman filter whose gains are scheduled along the reference, as the tracker's are):
x̂' = f(x̂, u) + L(t) (y - C x̂) (continuous) or x̂' = f(x̂, u) between samples and
x̂ <- x̂ + M_k (y_k - C x̂) at each t_k (sampled). ``KalmanFilterDesign.covariance(t)``
is the predicted covariance of x - x̂ (the band of the estimation-error figure and the
NEES's normalizer).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from pydrake.systems.controllers import (
    DiscreteTimeLinearQuadraticRegulator,
    LinearQuadraticRegulator,
)
from pydrake.systems.estimators import (
    DiscreteTimeSteadyStateKalmanFilter,
    SteadyStateKalmanFilter,
)
from pydrake.trajectories import PiecewisePolynomial

from systems.errors import DimensionError, SolverFailedError
from systems.estimation import covariance as cov
from systems.estimation.measurement import MeasurementModel, ProcessNoise
from systems.estimation.observability import check_observable_along, check_observable_at_goal
from systems.lqr.piecewise import from_arrays
from systems.lqr.stage2 import check_reference_matches
from systems.plants.plant import Plant
from systems.trajopt.dynamics import dynamics_derivatives
from systems.trajopt.reference import Reference
from systems.trajopt.reference_gate import check_reference_quality
from systems.validation import finite_array, instance_of, positive_real
from systems.weights import validated_positive_semidefinite

_log = logging.getLogger(__name__)

STIFF_STEP = 0.1
"""Largest RK4 step of the continuous filter Riccati equation times its measurement rate
2 lambda_max(C P0 C' V^-1) (the step is cut to it at the start)."""
RICCATI_HALVINGS = 6
MAX_RICCATI_STEPS = 200_000
"""RK4 steps along the reference beyond which the design refuses instead of integrating."""
"""Times the continuous filter's RK4 step is halved when its Riccati equation diverges (a
small V makes it stiff: its rate grows as P C' V^-1 C P) before the design fails."""

GAIN_KNOT_SPACING = 0.01
"""Largest seconds between the knots of the cubic Hermite L(t) (the Riccati grid is finer)."""

GAIN_KNOT_RATE_STEP = 0.5
"""Knot spacing of L(t) times the measurement rate 2 lambda_max(C P(t) C' V^-1) at most: P
falls as P0 / (1 + c P0 t) while that rate is large (P0 large against V), a transient a
0.01 s spacing cannot follow (a cubic through it overshoots to gains of the wrong sign)."""

GAIN_INTERPOLATION_TOLERANCE = 1e-3
"""Largest error of the Hermite L(t) at any Riccati node, relative to its segment's largest
|L| entry; a segment above it is split at its middle node until none is."""

STEADY_STATE_MISMATCH = 1e-6
"""Largest relative difference accepted between Drake's steady-state gain and ours."""


@dataclass(frozen=True, eq=False)
class KalmanFilterOptions:
    """Options of :func:`design_kalman_filter`.

    Attributes
    ----------
    P0 : array_like (n, n)
        Covariance of the initial estimation error x(t0) - x̂(t0), positive semidefinite.
    initial_estimate : array_like (n,), optional
        x̂(t0); default x_ref(t0).
    covariance_horizon : float
        Seconds after t_f over which the fixed-gain covariance is propagated (then held,
        or repeated sample by sample when sampled).
    check_observability : bool
        Run the rank tests (goal and reference); False only to study an unobservable case.
    riccati_step : float
        RK4 step of the continuous filter Riccati equation, in seconds; cut to ``STIFF_STEP``
        over the measurement rate where that is smaller, and halved up to
        ``RICCATI_HALVINGS`` times where the integration diverges (the sampled filter takes
        ``SUBSTEPS_PER_SAMPLE`` steps per sample period).
    """

    P0: np.ndarray
    initial_estimate: np.ndarray | None = None
    covariance_horizon: float = 5.0
    check_observability: bool = True
    riccati_step: float = 0.002

    def __post_init__(self):
        P0 = finite_array(self.P0, "KalmanFilterOptions.P0", (None, None))
        object.__setattr__(self, "P0", P0)
        if self.initial_estimate is not None:
            object.__setattr__(self, "initial_estimate", finite_array(
                self.initial_estimate, "KalmanFilterOptions.initial_estimate", (None,)))
        object.__setattr__(self, "covariance_horizon", positive_real(
            self.covariance_horizon, "KalmanFilterOptions.covariance_horizon"))
        instance_of(self.check_observability, "KalmanFilterOptions.check_observability",
                    (bool, np.bool_))
        object.__setattr__(self, "riccati_step", positive_real(
            self.riccati_step, "KalmanFilterOptions.riccati_step"))


@dataclass(frozen=True, eq=False)
class KalmanFilterDesign:
    """The two-stage filter as plain data (module docstring).

    Attributes
    ----------
    measurement : MeasurementModel
    process_noise : ProcessNoise
    initial_estimate, P0 : ndarray
        x̂(t0) and the covariance of x(t0) - x̂(t0).
    t0, t_f : float
    x_f, u_f, A_f : ndarray
        The goal and the plant's Jacobian there.
    C_f : ndarray (p, n)
        The measurement's Jacobian at the goal (C when linear).
    gain_trajectory : PiecewisePolynomial or None
        L(t) on [t0, t_f] (continuous measurement), cubic Hermite in P.
    sample_times, sample_gains : ndarray
        t_k < t_f and M_k (K, n, p) (sampled measurement; empty when continuous).
    steady_gain : ndarray (n, p)
        L_inf (continuous) or M_inf (sampled), from Drake's steady-state filter.
    steady_covariance : ndarray (n, n)
        The stationary P (continuous) or a-priori P^- (sampled) of the goal.
    covariance_times, covariances : ndarray
        The predicted covariance of x - x̂ on a grid (a time listed twice is a jump).
    """

    measurement: MeasurementModel
    process_noise: ProcessNoise
    initial_estimate: np.ndarray
    P0: np.ndarray
    t0: float
    t_f: float
    x_f: np.ndarray
    u_f: np.ndarray
    A_f: np.ndarray
    C_f: np.ndarray
    gain_trajectory: PiecewisePolynomial | None
    sample_times: np.ndarray
    sample_gains: np.ndarray
    steady_gain: np.ndarray
    steady_covariance: np.ndarray
    covariance_times: np.ndarray
    covariances: np.ndarray

    @property
    def num_states(self) -> int:
        """n, the size of the state."""
        return int(self.P0.shape[0])

    @property
    def sampled(self) -> bool:
        """True for a sampled measurement (the continuous-discrete filter)."""
        return self.measurement.sampled

    def gain(self, t: float) -> np.ndarray:
        """L(t) (continuous) or the update gain of the sample at t (sampled); steady from t_f."""
        if t >= self.t_f:
            return self.steady_gain.copy()
        if self.gain_trajectory is not None:
            return self.gain_trajectory.value(t)
        k = int(np.clip(round((t - self.t0) / self.measurement.sample_period), 0,
                        self.sample_times.size - 1))
        return self.sample_gains[k].copy()

    def covariance(self, t: float) -> np.ndarray:
        """Predicted covariance of x(t) - x̂(t) (after the update at a sample time)."""
        times = self.covariance_times
        if self.sampled and t > times[-1]:
            period = self.measurement.sample_period
            t = times[-1] - period + np.mod(t - times[-1], period)
        return cov.interpolate(times, self.covariances, float(t))

    def three_sigma(self, times) -> np.ndarray:
        """3 sqrt(diag P(t)) at each time, shape (n, len(times)): the band of the figure."""
        return np.column_stack([3.0 * np.sqrt(np.maximum(np.diag(self.covariance(t)), 0.0))
                                for t in np.asarray(times, dtype=float).reshape(-1)])


def design_kalman_filter(plant: Plant, reference: Reference, measurement: MeasurementModel,
                         process_noise: ProcessNoise, options: KalmanFilterOptions,
                         goal_state=None, goal_input=None,
                         allow_failed_reference: bool = False) -> KalmanFilterDesign:
    """The two-stage Kalman filter of ``plant`` along ``reference`` (module docstring).

    Parameters
    ----------
    plant : Plant
    reference : Reference
    measurement : MeasurementModel
        C (p, n), V; continuous or sampled.
    process_noise : ProcessNoise
        W (n, n), the PSD of w in x' = f(x, u) + w.
    options : KalmanFilterOptions
    goal_state, goal_input : array_like, optional
        (x_f, u_f) of the steady-state stage; default the reference's goal (or last knot)
        and u_ref(t_f). The LQG design passes the tracker's.
    allow_failed_reference : bool
        Design along a reference of quality "failed" (with a warning) instead of
        refusing it (systems/trajopt/reference_gate.py).

    Returns
    -------
    KalmanFilterDesign

    Raises
    ------
    FailedReferenceError
        The reference is "failed" and ``allow_failed_reference`` is False.
    UnobservableError
        (A_f, C) at the goal or the linearization along the reference is not observable.
    DimensionError, MatrixConditionError, IdentityMismatchError
        Sizes that do not match the plant, P0 or W not positive semidefinite, a reference
        of another plant.
    SolverFailedError
        Drake's steady-state filter fails, or disagrees with the algebraic Riccati equation.
    """
    instance_of(plant, "design_kalman_filter plant", Plant)
    instance_of(measurement, "design_kalman_filter measurement", MeasurementModel)
    instance_of(process_noise, "design_kalman_filter process_noise", ProcessNoise)
    instance_of(options, "design_kalman_filter options", KalmanFilterOptions)
    check_reference_matches(plant, reference)
    check_reference_quality(reference, "design_kalman_filter", allow_failed_reference)
    measurement.check_plant(plant)
    if process_noise.num_states != plant.n:
        raise DimensionError(f"ProcessNoise.W is {process_noise.num_states} x "
                             f"{process_noise.num_states}; {plant.name} has n = {plant.n}")
    P0 = validated_positive_semidefinite(options.P0, plant.n, "KalmanFilterOptions.P0")
    x_hat0 = reference.x(reference.t0) if options.initial_estimate is None \
        else finite_array(options.initial_estimate, "initial_estimate", (plant.n,))
    x_f = reference.x_final if goal_state is None else finite_array(goal_state, "goal_state",
                                                                    (plant.n,))
    u_f = reference.u_final if goal_input is None else finite_array(goal_input, "goal_input",
                                                                    (plant.m,))
    A_f = plant.jacobians(x_f, u_f)[0]
    C_f = measurement.jacobian(x_f)
    t0, t_f = reference.t0, reference.t_f
    common = dict(measurement=measurement, process_noise=process_noise, initial_estimate=x_hat0,
                  P0=P0, t0=t0, t_f=t_f, x_f=x_f, u_f=u_f, A_f=A_f, C_f=C_f)
    step = _riccati_step(options.riccati_step, measurement, C_f, P0)
    if (t_f - t0) / step > MAX_RICCATI_STEPS:
        raise SolverFailedError(
            f"the Kalman filter of {plant.name}: its Riccati equation is too stiff to integrate "
            f"({(t_f - t0) / step:.3g} RK4 steps of {step:.3g} s: P0 is large against V); raise "
            "V (MeasurementModel) or lower KalmanFilterOptions.P0", status="riccati_stiff")
    for halving in range(RICCATI_HALVINGS + 1):  # a stiff equation (small V) needs finer steps
        grid = _jacobian_grid(plant, reference, measurement, step)
        C = measurement.C if measurement.linear else measurement.jacobians(
            reference.state_trajectory().vector_values(np.minimum(grid.times, t_f)))
        if options.check_observability and halving == 0:
            check_observable_at_goal(plant, A_f, C_f)
            check_observable_along(plant, grid, C)
        try:
            if measurement.sampled:
                return _sampled_design(grid, C, common, options.covariance_horizon, plant.name)
            return _continuous_design(grid, C, common, options.covariance_horizon, plant.name)
        except FloatingPointError as error:
            if measurement.sampled or halving == RICCATI_HALVINGS:
                raise SolverFailedError(
                    f"the Kalman filter of {plant.name}: {error} (RK4 step {step:g} s); lower "
                    "KalmanFilterOptions.riccati_step or raise V", status="riccati_diverged"
                ) from error
            _log.info("the filter Riccati equation of %s diverged with RK4 step %g s (%s); "
                      "halving the step", plant.name, step, error)
            step /= 2.0
    raise AssertionError("unreachable")


def _riccati_step(step: float, measurement: MeasurementModel, C, P0) -> float:
    """``step``, or less where the measurement term makes the Riccati equation stiff: its rate
    2 lambda_max(C P0 C' V^-1) times the step at most STIFF_STEP (RK4's error is then small)."""
    if measurement.sampled:
        return step
    C = np.atleast_2d(C)
    rate = 2.0 * float(np.max(np.abs(np.linalg.eigvals(
        C @ P0 @ C.T @ np.linalg.inv(np.atleast_2d(measurement.V))))))
    return step if rate * step <= STIFF_STEP else STIFF_STEP / rate


def _jacobian_grid(plant: Plant, reference: Reference, measurement: MeasurementModel,
                   step: float) -> cov.JacobianGrid:
    """A(t) along the reference on the RK4 grid: step ``step`` (continuous) or
    SUBSTEPS_PER_SAMPLE steps per sample period up to the first sample at or after t_f."""
    t0, t_f = reference.t0, reference.t_f
    x_ref, u_ref = reference.state_trajectory(), reference.input_trajectory()
    derivatives = dynamics_derivatives(plant, "generated")

    def jacobian(times):
        times = np.minimum(times, t_f)
        return derivatives(x_ref.vector_values(times), u_ref.vector_values(times))[1]

    if not measurement.sampled:
        return cov.JacobianGrid(jacobian, t0, t_f, step)
    period = measurement.sample_period
    samples = max(1, int(np.ceil((t_f - t0) / period - 1e-9)))
    return cov.JacobianGrid(jacobian, t0, t0 + samples * period,
                            period / cov.SUBSTEPS_PER_SAMPLE)


def _continuous_design(grid, C_grid, common: dict, horizon: float,
                       name: str) -> KalmanFilterDesign:
    V, C = common["measurement"].V, common["C_f"]
    W, A_f = common["process_noise"].W, common["A_f"]
    times, P, dP = cov.continuous_riccati(grid, common["P0"], C_grid, V, W)
    CtVinv = np.linalg.solve(V, C).T
    if C_grid.ndim == 2:  # linear: L = P C^T V^-1 is cubic Hermite with L' = P' C^T V^-1
        gains = P @ CtVinv
        rates = 2.0 * np.max(np.abs(np.linalg.eigvals(C @ gains)), axis=-1)
        knots = _gain_knots(times, gains, dP @ CtVinv, rates)
        gain_trajectory = from_arrays(times[knots], cov.hermite_coefficients(
            times[knots], gains[knots], dP[knots] @ CtVinv))
    else:  # C(t) varies: L at every RK4 node, linear in between
        gains = P @ np.swapaxes(np.linalg.solve(V, C_grid[::2]), 1, 2)
        slopes = np.diff(gains, axis=0) / np.diff(times)[:, None, None]
        gain_trajectory = from_arrays(times, np.stack([gains[:-1], slopes], axis=-1))
    L_inf = _drake_gain(SteadyStateKalmanFilter, A_f, C, W, V, name, "continuous")
    P_inf = cov.symmetric(LinearQuadraticRegulator(A_f.T, C.T, W, V)[1])
    _check_agreement(L_inf, P_inf @ CtVinv, name)
    post_t, post_P = cov.fixed_gain_continuous(A_f, C, V, W, L_inf, P[-1], common["t_f"], horizon)
    return KalmanFilterDesign(
        **common, gain_trajectory=gain_trajectory, sample_times=np.zeros(0),
        sample_gains=np.zeros((0,) + L_inf.shape), steady_gain=L_inf, steady_covariance=P_inf,
        covariance_times=np.concatenate([times, post_t]),
        covariances=np.concatenate([P, post_P]))


def _gain_knots(times, gains, slopes, rates) -> np.ndarray:
    """Indices of the Riccati nodes that carry the knots of the cubic Hermite L(t).

    Spaced ``min(GAIN_KNOT_SPACING, GAIN_KNOT_RATE_STEP / rate)`` apart (``rate`` the
    measurement rate 2 lambda_max(C P C' V^-1) at the left knot), then every segment whose
    cubic misses L at one of its inner nodes by more than ``GAIN_INTERPOLATION_TOLERANCE``
    times its largest |L| entry is split at its middle node, until none does (a segment of
    one step has no inner node: the loop ends).

    Parameters
    ----------
    times : ndarray (N + 1,)
        The Riccati nodes.
    gains, slopes : ndarray (N + 1, n, p)
        L = P C' V^-1 and L' = P' C' V^-1 there.
    rates : ndarray (N + 1,)
        The measurement rate at each node, 1/s.
    """
    spacing = np.minimum(GAIN_KNOT_SPACING, GAIN_KNOT_RATE_STEP / np.maximum(rates, 1e-300))
    knots, last = [0], times.size - 1
    while knots[-1] < last:
        i = knots[-1]
        j = int(np.searchsorted(times, times[i] + spacing[i] * (1 + 1e-9), side="right")) - 1
        knots.append(min(max(j, i + 1), last))
    knots = np.array(knots)
    while True:
        error = _hermite_error(times, gains, slopes, knots)
        long_enough = np.diff(knots) > 1
        split = long_enough & (error > GAIN_INTERPOLATION_TOLERANCE)
        if not np.any(split):
            return knots
        middles = (knots[:-1][split] + knots[1:][split]) // 2
        knots = np.union1d(knots, middles)


def _hermite_error(times, gains, slopes, knots) -> np.ndarray:
    """Per segment: the largest |cubic - L| at its nodes over its largest |L| entry."""
    coefficients = cov.hermite_coefficients(times[knots], gains[knots], slopes[knots])
    segment = np.clip(np.searchsorted(knots, np.arange(times.size), side="right") - 1, 0,
                      knots.size - 2)
    local = (times - times[knots][segment])[:, None, None]
    c = coefficients[segment]
    value = c[..., 0] + local * (c[..., 1] + local * (c[..., 2] + local * c[..., 3]))
    miss = np.max(np.abs(value - gains), axis=(1, 2))
    scale = np.maximum(np.max(np.abs(gains[knots]), axis=(1, 2)), 1e-300)
    scale = np.maximum(scale[:-1], scale[1:])
    error = np.zeros(knots.size - 1)
    np.maximum.at(error, segment, miss / scale[segment])
    return error


def _sampled_design(grid, C_grid, common: dict, horizon: float,
                    name: str) -> KalmanFilterDesign:
    measurement = common["measurement"]
    C, V, Ts = common["C_f"], measurement.V, measurement.sample_period
    W, A_f, t0, t_f = common["process_noise"].W, common["A_f"], common["t0"], common["t_f"]
    sample_times = t0 + Ts * np.arange(grid.steps // cov.SUBSTEPS_PER_SAMPLE)
    sample_times = sample_times[sample_times < t_f]
    gains, times, covariances, prior = cov.sampled_riccati(grid, sample_times.size,
                                                           common["P0"], C_grid, V, W)
    A_d, W_d = cov.van_loan(A_f, W, Ts)
    L_d = _drake_gain(DiscreteTimeSteadyStateKalmanFilter, A_d, C, W_d, V, name, "sampled")
    M_inf = np.linalg.solve(A_d, L_d)
    P_prior_inf = cov.symmetric(DiscreteTimeLinearQuadraticRegulator(A_d.T, C.T, W_d, V)[1])
    _check_agreement(M_inf, cov.kalman_update(P_prior_inf, C, V)[0], name)
    first = t0 + Ts * sample_times.size
    if sample_times.size == 0:
        prior = common["P0"]
    post_t, post_P = cov.fixed_gain_sampled(A_f, C, V, W, M_inf, prior, first, Ts,
                                            max(1, int(np.ceil(horizon / Ts))))
    if gains.size == 0:
        gains = np.zeros((0,) + M_inf.shape)
    return KalmanFilterDesign(
        **common, gain_trajectory=None, sample_times=sample_times, sample_gains=gains,
        steady_gain=M_inf, steady_covariance=P_prior_inf,
        covariance_times=np.concatenate([times, post_t]) if times.size else post_t,
        covariances=np.concatenate([covariances, post_P]) if times.size else post_P)


def _drake_gain(function, A, C, W, V, name: str, kind: str) -> np.ndarray:
    try:
        return np.asarray(function(A, C, W, V), dtype=float)
    except (RuntimeError, SystemExit) as error:
        raise SolverFailedError(
            f"Drake's {kind} steady-state Kalman filter at the goal of {name} failed "
            f"({error}); (A_f, C) must be detectable and (A_f, W^(1/2)) stabilizable: add "
            f"process noise on every unstable mode or measure more states",
            status="kalman_failed") from error


def _check_agreement(drake_gain: np.ndarray, ours: np.ndarray, name: str) -> None:
    scale = max(1.0, float(np.max(np.abs(ours))))
    difference = float(np.max(np.abs(drake_gain - ours)))
    if difference > STEADY_STATE_MISMATCH * scale:
        raise SolverFailedError(
            f"Drake's steady-state Kalman gain at the goal of {name} differs from the "
            f"algebraic Riccati solution by {difference:.3g}; the goal's noise model is "
            f"ill-conditioned: scale V and W", status="kalman_mismatch")
    _log.info("steady-state Kalman gain of %s agrees with the ARE to %.2e", name, difference)
