"""Figures of the chapter-3 study (paper Figs. 3.2-3.11 and the region-of-attraction funnel)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from diagrams.monte_carlo.records import STATE_SIGNAL

REFERENCE_STYLE = {"color": "tab:blue", "lw": 2.0, "label": "reference"}
RUN_COLOR = "tab:red"
START_COLOR = "tab:green"
DPI = 120


def _save(figure, path: Path) -> Path:
    figure.tight_layout()
    figure.savefig(path, dpi=DPI)
    plt.close(figure)
    return path


def _reference_samples(reference, count: int = 400) -> np.ndarray:
    return reference.x(np.linspace(reference.t0, reference.t_f, count))


def gains(tracker, problem, out: Path) -> tuple[Path, str]:
    """K(t) on [t0, t_f], then K_inf (Figs. 3.2, 3.8)."""
    times = np.linspace(tracker.t0, tracker.t_f + 0.15 * (tracker.t_f - tracker.t0), 600)
    values = np.array([tracker.gain(t).reshape(-1) for t in times])
    figure, axis = plt.subplots(figsize=(6.4, 3.6))
    for j in range(values.shape[1]):
        axis.plot(times, values[:, j], label=f"K_{j + 1}(t)")
    axis.axvline(tracker.t_f, color="k", ls=":", lw=1.0, label="t_f (stage 1 after)")
    axis.set_xlabel("t [s]")
    axis.set_ylabel("gain")
    axis.legend(fontsize=8)
    axis.set_title(f"{problem.label}: time-varying LQR gains")
    path = _save(figure, out / f"{problem.name}_gains.png")
    return path, (f"K(t) of stage 2 and K_inf of stage 1 after t_f, {problem.label} "
                  f"(paper Fig. {problem.figure_numbers['gains']}).")


def trajectories(reference, outcome, problem, kind: str, out: Path) -> tuple[Path, str]:
    """Closed-loop runs around the reference (Figs. 3.3-3.7, 3.9-3.11)."""
    x_ref = _reference_samples(reference)
    three_d = reference.num_states == 3
    figure = plt.figure(figsize=(6.4, 5.0))
    axis = figure.add_subplot(projection="3d") if three_d else figure.add_subplot()
    alpha = 0.8 if outcome.num_runs <= 20 else max(0.05, 20.0 / outcome.num_runs)
    for record in outcome.trajectories:
        states = record.signals[STATE_SIGNAL].values
        axis.plot(*states[: reference.num_states], color=RUN_COLOR, lw=0.6, alpha=alpha)
    starts = outcome.samples.initial_states
    axis.scatter(*starts.T[: reference.num_states], color=START_COLOR, s=6 if kind != "many"
                 else 1, label="initial states", zorder=3)
    axis.plot(*x_ref, **REFERENCE_STYLE)
    axis.set_xlabel("x1")
    axis.set_ylabel("x2")
    if three_d:
        axis.set_zlabel("x3")
    axis.legend(fontsize=8, loc="best")
    axis.set_title(f"{problem.label}: {outcome.num_runs} runs "
                   f"({'t\u2032 uniform' if kind == 'random' else 'from t0'}), "
                   f"success {outcome.success_rate:.1%}")
    path = _save(figure, out / f"{problem.name}_{kind}.png")
    return path, (f"{problem.label}: {outcome.num_runs} closed-loop runs (red) around the "
                  f"reference (blue), paper Fig. {problem.figure_numbers[kind]}.")


def funnel(reference, estimates, problem, out: Path) -> tuple[Path, str]:
    """Estimated radius r(t') and the funnel x_ref_i(t) +- r(t) of each state component."""
    n = reference.num_states
    figure, axes = plt.subplots(1, n + 1, figsize=(4.0 * (n + 1), 3.8))
    styles = {False: ("unsaturated", "tab:orange"), True: ("|u| <= 5", "tab:purple")}
    times = np.linspace(reference.t0, reference.t_f, 400)
    x_ref = reference.x(times)
    for saturate in (False, True):
        estimate, (name, color) = estimates[saturate], styles[saturate]
        capped = np.isinf(estimate.rejected)
        label = name + (" (open: >= cap)" if capped.any() else "")
        axes[0].step(estimate.start_times, estimate.radii, where="post", color=color, label=label)
        axes[0].scatter(estimate.start_times, estimate.radii, s=18, color=color,
                        facecolors=np.where(capped, "none", color))
        # r(t) held from each start time t' to the next, the funnel's width
        held = estimate.radii[np.searchsorted(estimate.start_times, times, side="right") - 1]
        for i in range(n):
            axes[i + 1].fill_between(times, x_ref[i] - held, x_ref[i] + held, color=color,
                                     alpha=0.25 if saturate else 0.12, lw=0, label=name)
    for i in range(n):
        axes[i + 1].plot(times, x_ref[i], **REFERENCE_STYLE)
        axes[i + 1].set_xlabel("t [s]")
        axes[i + 1].set_ylabel(f"x{i + 1}")
        axes[i + 1].set_title(f"funnel around x_ref,{i + 1}(t)")
    axes[1].legend(fontsize=8)
    axes[0].set_xlabel("t' [s]")
    axes[0].set_ylabel("largest all-converging ball radius")
    axes[0].legend(fontsize=8)
    axes[0].set_title(f"{problem.label}: region of attraction")
    path = _save(figure, out / f"{problem.name}_funnel.png")
    return path, (f"{problem.label}: sampled region-of-attraction radius r(t') along the "
                  "reference without and with saturation, and the funnel x_ref(t) +- r(t) per "
                  "state (beyond the paper; open markers: no failure up to the largest radius "
                  "tried).")


def estimation_errors(series, reference, out: Path) -> tuple[Path, str]:
    """LQG: x - x̂ of a few runs per state, inside the filter's predicted +-3 sigma band."""
    names = ("theta [rad]", "theta_dot [rad/s]")
    figure, axes = plt.subplots(series.errors.shape[1], 1, figsize=(6.4, 5.0), sharex=True)
    for i, axis in enumerate(np.atleast_1d(axes)):
        axis.fill_between(series.times, -series.three_sigma[i], series.three_sigma[i],
                          color="tab:blue", alpha=0.2, label="predicted +-3 sigma")
        for run in series.errors:
            axis.plot(series.times, run[i], color=RUN_COLOR, lw=0.6, alpha=0.8)
        axis.axvline(reference.t_f, color="k", ls=":", lw=1.0)
        axis.set_ylabel(f"error {names[i] if i < len(names) else i}")
    axis.set_xlabel("t [s] (t_f dotted: the steady-state filter after)")
    axis.legend(fontsize=8, loc="upper right")
    path = _save(figure, out / "pendulum_lqg_estimation_error.png")
    return path, ("LQG on the pendulum swing-up measuring its angle only: estimation errors "
                  "x - x̂ of the first runs and the Kalman filter's predicted 3-sigma band.")
