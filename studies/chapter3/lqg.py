"""LQG tracking of the pendulum swing-up on its angle alone (beyond the paper: its Sec. 5.2).

The chapter's two-stage tracker (Q = diag(10, 1), R = 20, saturated at |u| <= 5) acts on the
estimate of the two-stage Kalman filter (``systems.estimation``): the pendulum measures its
angle only, y = theta + v (v white, PSD ``MEASUREMENT_PSD``), under process noise on the
angular acceleration (PSD ``PROCESS_PSD``). The same seeded runs (x0 ~ N(x_ref(t0), P0),
one noise seed each) drive three loops: the LQG controller, the tracker fed the raw
measurement (theta measured, theta_dot from the reference: what the filter is worth) and
the tracker on the true state (what the measurement costs). Checked: the filter is
consistent (the average NEES lies in its 95 % chi-square band at most times, and the
errors inside the predicted 3-sigma band), and it estimates better than the raw
measurement. Success is judged with ``SUCCESS_TOLERANCE`` (the noise keeps the state moving).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from diagrams.lqg_loop import (
    LOOP_ESTIMATORS,
    LqgClosedLoopFactory,
    LqgJudge,
    estimation_error_series,
    lqg_nees_band,
    lqg_samples,
)
from diagrams.monte_carlo import run_monte_carlo
from diagrams.tracking_judge import TrackingJudge
from studies.chapter3 import figures
from studies.harness.results import Table
from systems.estimation import (
    KalmanFilterOptions,
    ProcessNoise,
    design_lqg_tracker,
    measure_states,
    position_states,
)
from systems.executors import InProcessExecutor
from systems.lqr import TwoStageTrackerOptions

MEASUREMENT_PSD = 1e-4  # rad^2 s
PROCESS_PSD = 0.05  # (rad/s^2)^2 s, on theta_ddot
P0 = np.diag([0.01, 0.04])
NOISE_INTERVAL = 0.01  # s, hold of the simulated white noise
SUCCESS_TOLERANCE = 0.5  # rad and rad/s: the noise keeps the state moving about the goal
EXTRA_TIME = 1.5  # s after t_f
MIN_BAND_FRACTION = 0.8
MIN_INSIDE_THREE_SIGMA = 0.97
LABELS = {"kalman": "Kalman filter (LQG)", "raw": "raw measurement",
          "exact": "exact state (no measurement)"}
COLUMNS = ["controller fed", "runs", "success rate", "final error median", "max deviation median",
           "RMS estimation error median", "mean NEES median", "wall [s]", "per run [ms]"]


def run_lqg(plant, reference, Q, R, config, mc, out, result) -> None:
    """Design, run the three loops on the same samples, tabulate, check, draw."""
    lqg = design_lqg_tracker(
        plant, reference, TwoStageTrackerOptions(Q=Q, R=R),
        measure_states(plant, position_states(plant), MEASUREMENT_PSD,
                       noise_interval=NOISE_INTERVAL),
        ProcessNoise(np.diag([0.0, PROCESS_PSD]), NOISE_INTERVAL), KalmanFilterOptions(P0))
    count = 6 if config.quick else 24
    executor = config.executor if config.executor is not None or not config.quick \
        else InProcessExecutor()  # quick: a few runs, no pool to start
    end_time = reference.t_f + EXTRA_TIME
    samples = lqg_samples(lqg, count, config.rng(900), end_time)
    judge = LqgJudge(TrackingJudge.for_tracker(lqg.tracker, SUCCESS_TOLERANCE), lqg)
    table = Table("LQG tracking on the angle alone (beyond the paper, Sec. 5.2)", COLUMNS, [],
                  note=f"pendulum swing-up; y = theta + v, PSD {MEASUREMENT_PSD:g} rad^2 s; "
                  f"process noise on theta_ddot, PSD {PROCESS_PSD:g}; x0 ~ N(x_ref(t0), P0), "
                  f"P0 = diag({np.diag(P0).tolist()}); the same samples and noise seeds in each "
                  f"row; success: |x(t_f + {EXTRA_TIME:g}) - x_f|_2 <= {SUCCESS_TOLERANCE}.")
    outcomes = {}
    for estimator in LOOP_ESTIMATORS:
        outcome = run_monte_carlo(LqgClosedLoopFactory(plant, lqg, estimator), judge, samples,
                                  dataclasses.replace(mc, keep_trajectories=count),
                                  config.progress, f"pendulum LQG {estimator}",
                                  executor=executor)
        outcomes[estimator] = outcome
        table.rows.append(_row(LABELS[estimator], outcome))
    result.tables.append(table)
    _checks(lqg, outcomes, end_time, result)
    kept = [record for record in outcomes["kalman"].trajectories if not record.failure][:6]
    series = estimation_error_series(kept, lqg, np.linspace(reference.t0, end_time, 300))
    result.figures.append(figures.estimation_errors(series, reference, out))


def _row(label: str, outcome) -> list:
    def median(name):
        values = outcome.metric(name)
        return float(np.nanmedian(values)) if np.any(np.isfinite(values)) else float("nan")

    return [label, outcome.num_runs, outcome.success_rate, median("final_error"),
            median("max_deviation"), median("rms_estimation_error"), median("mean_nees"),
            outcome.wall_s, outcome.ms_per_run]


def _checks(lqg, outcomes, end_time, result) -> None:
    kalman = outcomes["kalman"]
    finished = [record for record in kalman.trajectories if not record.failure]
    result.check("LQG pendulum: every Kalman-filter run finished", len(finished) ==
                 kalman.num_runs, f"{len(finished)} of {kalman.num_runs}")
    times = np.linspace(0.05, end_time, 40)
    band = lqg_nees_band(finished, lqg, times)
    result.check(f"LQG pendulum: average NEES in its 95 % chi-square band at >= "
                 f"{MIN_BAND_FRACTION:.0%} of the times (the filter is consistent)",
                 band.fraction_inside >= MIN_BAND_FRACTION,
                 f"{band.fraction_inside:.0%} inside [{band.lower:.2f}, {band.upper:.2f}], "
                 f"mean {np.mean(band.average):.2f} (n = 2), {band.runs} runs")
    inside = estimation_error_series(finished, lqg, times).fraction_inside
    result.check(f"LQG pendulum: >= {MIN_INSIDE_THREE_SIGMA:.0%} of the estimation errors "
                 f"inside the predicted 3-sigma band", inside >= MIN_INSIDE_THREE_SIGMA,
                 f"{inside:.1%}")
    filtered = np.nanmedian(kalman.metric("rms_estimation_error"))
    raw = np.nanmedian(outcomes["raw"].metric("rms_estimation_error"))
    result.check("LQG pendulum: the filter estimates better than the raw measurement",
                 filtered < raw, f"median RMS error {filtered:.3g} vs {raw:.3g}")
