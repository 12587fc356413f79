"""The comparison under noise: the LQR on the exact state, on the raw measurements, and LQG.

For the pendulum and cart-pole cases (``NOISY_CASES``; the cart-pole is ``cart_pole.sdf``,
a model file) the case's first LQR variant's
weights are given partial, noisy measurements (``systems.estimation``): the pendulum
measures its angle, the cart-pole its two positions, y = C x + v with v white noise of
density V (``MEASUREMENT_PSD``); the process noise w is white of density
W = diag(W_i^2 tau / 3), whose integral over a sampling time has the variance of the
case's uniform disturbance class (|w_i| <= W_i held over tau). The filter and tracker are
designed along the reference from the tube's first node on (s = 0, ``sliced_reference``),
with the prior P0 = diag(delta_i^2 / 3), the covariance of the initial states drawn
uniform in the first node box. Three loops run from the same initial states under the
same noise seeds (``diagrams.lqg_loop``: one seed draws the same w in each):

- ``lqr`` (exact x): the saturated two-stage tracker on the true state;
- ``lqr_raw`` (y): the same tracker fed x_ref + C^+ (y - C x_ref), the measured states as
  they come and the reference for the rest: what the filter is worth;
- ``lqg`` (x̂): the tracker on the two-stage Kalman filter's estimate.

The tube judge scores every run as it scores the other controllers; the estimation error
of what the tracker acts on (x_raw, x̂) is read from the kept runs, the LQG's drawn with
its predicted 3-sigma band.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from diagrams.lqg_loop import LqgClosedLoopFactory, estimation_errors
from diagrams.monte_carlo import MonteCarloSamples, run_monte_carlo
from studies.compare.runs import compute_per_sample_ms, simulation_options
from studies.harness.results import Table
from systems.estimation import (
    KalmanFilterOptions,
    ProcessNoise,
    design_lqg_tracker,
    measure_states,
    position_states,
)
from systems.lqr import TwoStageTrackerOptions
from systems.trajopt.reference import Reference

NOISY_CASES = ("pendulum_w", "cart_pole_w")
"""The cases with the noisy loops: the pendulum (its angle measured) and the cart-pole of
``cart_pole.sdf`` (its two positions)."""
MEASUREMENT_PSD = {"pendulum_w": 1e-6, "cart_pole_w": 1e-6}
"""V of y = C x + v per case (units of y^2 s): averaged over an interval T, the error's
standard deviation is sqrt(V / T), 0.01 (rad, m) for T = 0.01 s."""
NOISE_INTERVAL_FRACTION = 0.5
"""Hold interval of the simulated white noises, as a fraction of tau."""
LOOPS = (("lqr", "exact"), ("lqr_raw", "raw"), ("lqg", "kalman"))
"""(row name, estimator) of the three noisy loops, each ``LqgClosedLoopFactory``'s."""
BAND_POINTS = 40
"""Times of the estimation-error figure and of the 3-sigma check."""


def sliced_reference(reference: Reference, t_start: float) -> Reference:
    """``reference`` from ``t_start`` on, on run time s = t - t_start (s = 0 at t_start).

    A knot is inserted at t_start with the spline's own value and slope there, so the state
    spline (cubic Hermite) and the input are unchanged on [t_start, t_f]."""
    times = reference.times
    keep = times > t_start + 1e-9
    trajectory = reference.state_trajectory()
    x0 = trajectory.value(t_start).reshape(-1)
    slope = trajectory.derivative(1).value(t_start).reshape(-1)
    left = reference.left_state_derivatives
    if left.size:
        left = np.column_stack([slope, left[:, keep]])
    return dataclasses.replace(
        reference, times=np.concatenate([[t_start], times[keep]]) - t_start,
        states=np.column_stack([x0, reference.states[:, keep]]),
        state_derivatives=np.column_stack([slope, reference.state_derivatives[:, keep]]),
        inputs=np.column_stack([reference.u(t_start).reshape(-1), reference.inputs[:, keep]]),
        left_state_derivatives=left)


def design_case_lqg(case):
    """The LQG tracker of the case (module docstring) along the sliced reference."""
    variant = case.lqr_variants[0]
    plant, interval = case.plant, NOISE_INTERVAL_FRACTION * case.tau
    reference = sliced_reference(case.setup.reference, case.t_start)
    measurement = measure_states(plant, position_states(plant), MEASUREMENT_PSD[case.name],
                                 noise_interval=interval)
    noise = ProcessNoise(np.diag(case.disturbance_bound ** 2 * case.tau / 3.0), interval)
    prior = KalmanFilterOptions(P0=np.diag(case.tube.delta ** 2 / 3.0))
    return design_lqg_tracker(plant, reference, TwoStageTrackerOptions(
        Q=variant.Q, R=variant.R), measurement, noise, prior)


def run_noisy(case, lqg, states: np.ndarray, end: float, rng: np.random.Generator,
              keep: int, progress=None, executor=None) -> dict:
    """The three loops of ``LOOPS`` from ``states`` over [0, end], one seed per state (the
    study's worker pool, or ``executor``)."""
    count = states.shape[0]
    samples = MonteCarloSamples(states, np.zeros(count), np.full(count, end),
                                rng.integers(0, 2**62, size=count))
    results = {}
    for name, estimator in LOOPS:
        loop = LqgClosedLoopFactory(case.plant, lqg, estimator)
        results[name] = run_monte_carlo(
            loop, case.judge(), samples,
            simulation_options(case, count, keep if estimator != "exact" else 0), progress,
            f"{case.name} noise {name}", executor)
    return results


def band_times(case, end: float) -> np.ndarray:
    return np.linspace(0.0, end, BAND_POINTS)


def inside_band(case, lqg, kalman_runs, end: float) -> float:
    """Fraction of (run, state, time) points with |x - x̂| inside 3 sqrt(P_ii(s))."""
    times = band_times(case, end)
    errors = estimation_errors(kalman_runs.trajectories, times)
    band = lqg.kalman.three_sigma(times)
    return float(np.mean(np.abs(errors) <= band[None]))


def noisy_rows(case, results: dict, end: float) -> list[list]:
    """One row per loop; the estimation error of the kept runs (0 for the exact state)."""
    rows = []
    for name, estimator in LOOPS:
        mc = results[name]
        estimation = 0.0 if estimator == "exact" else rms_estimation_error(case, mc, end)
        rows.append([case.name, name, mc.num_runs, float(np.mean(mc.metric("in_tube_dense") > 0)),
                     float(np.mean(mc.metric("reached_goal") > 0)), float(np.mean(mc.success)),
                     float(np.nanmedian(mc.metric("tracking_max"))),
                     float(np.nanmedian(mc.metric("effort"))),
                     estimation,
                     compute_per_sample_ms(case, mc, end)])
    return rows


def rms_estimation_error(case, kalman_runs, end: float) -> float:
    """RMS over runs, times and states of (x_i - x̂_i) / delta_i."""
    errors = estimation_errors(kalman_runs.trajectories, band_times(case, end))
    return float(np.sqrt(np.mean((errors / case.tube.delta[None, :, None]) ** 2)))


def noisy_table(rows: list, quick: bool) -> Table:
    return Table(
        "Under noise, on partial measurements: the LQR on x, on raw y, and LQG"
        + (" (quick sizes)" if quick else ""),
        ["case", "controller", "runs", "in tube between samples (dense)", "reach goal",
         "success (continuous time)", "tracking error max (median)", "effort (median)",
         "estimation error RMS (half-widths)", "compute per sample ms"], rows,
        note="The same initial states as the other classes and one noise seed per state, the "
             "same for the three loops: w white of density diag(W_i^2 tau / 3) (the variance of "
             "the uniform class over tau), y = C x + v (the pendulum's angle; the cart-pole's "
             "cart position and angle) with v white. lqr: the two-stage tracker on the exact "
             "state; lqr_raw: on x_ref + C^+ (y - C x_ref); lqg: on the two-stage Kalman "
             "filter's estimate (prior P0 = diag(delta^2 / 3), the spread of the initial "
             "states). Verdicts and tracking error as in the runs table; estimation error: of "
             "what the tracker acts on (x_raw, x_hat), in tube half-widths.")


def estimation_figure(case, lqg, kalman_runs, end: float, directory: Path) -> tuple[Path, str]:
    """Each state's estimation error x_i - x̂_i of the kept LQG runs, with +-3 sqrt(P_ii)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    times = band_times(case, end)
    errors = estimation_errors(kalman_runs.trajectories, times)
    band = lqg.kalman.three_sigma(times)
    names = case.plant.state_names
    fig, axes = plt.subplots(1, len(names), figsize=(3.6 * len(names), 3.2), squeeze=False)
    for i, ax in enumerate(axes[0]):
        for run in errors:
            ax.plot(times, run[i], color="tab:blue", lw=0.6, alpha=0.6)
        ax.fill_between(times, -band[i], band[i], color="tab:orange", alpha=0.25,
                        label="predicted 3 sigma")
        measured = " (measured)" if names[i] in lqg.measurement.output_names or np.any(
            lqg.measurement.C[:, i]) else ""
        ax.set_title(f"{names[i]}{measured}", fontsize=9)
        ax.set_xlabel("s [s]")
        ax.legend(loc="best", fontsize=6)
    axes[0][0].set_ylabel("x - x_hat")
    fig.suptitle(f"{case.name}: LQG estimation error of {errors.shape[0]} runs and its "
                 "predicted 3-sigma band", fontsize=10)
    fig.tight_layout()
    path = directory / f"figure_estimation_{case.name}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path, (f"{case.name}: estimation error x - x_hat of the LQG runs (blue) against "
                  "the filter's predicted band +-3 sqrt(P_ii(s)) (orange), per state; the "
                  "same initial states and noise seeds as the other noisy loops.")
