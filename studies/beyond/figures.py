"""Figures of the ``beyond`` study: references, closed-loop runs, funnels, the 4-D abstraction."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from diagrams.monte_carlo.records import INPUT_SIGNAL, STATE_SIGNAL

DPI = 110
REFERENCE_STYLE = {"color": "tab:blue", "lw": 2.0, "label": "reference"}
RUN_COLOR = "tab:red"
MAX_PANELS = 6
"""Most state components drawn (the quadrotor's 12 states: its first 6, the pose)."""


def _save(figure, path: Path) -> Path:
    figure.tight_layout()
    figure.savefig(path, dpi=DPI)
    plt.close(figure)
    return path


def _panels(count: int, width: float = 3.6, height: float = 2.6):
    columns = min(count, 3)
    rows = -(-count // columns)
    figure, axes = plt.subplots(rows, columns, figsize=(width * columns, height * rows),
                                squeeze=False)
    for axis in axes.flat[count:]:
        axis.set_visible(False)
    return figure, list(axes.flat[:count])


def references(solved: list, state_names, input_names, title: str,
               path: Path) -> tuple[Path, str]:
    """States and inputs of several references of one plant against time."""
    states = list(range(min(len(state_names), MAX_PANELS)))
    figure, axes = _panels(len(states) + len(input_names))
    for item in solved:
        r = item.reference
        t = np.linspace(r.t0, r.t_f, 600)
        label = f"{item.method}, {item.final_time} t_f ({r.t_f:.2f} s)"
        x, u = r.x(t), r.u(t)
        for k, i in enumerate(states):
            axes[k].plot(t, x[i], lw=1.4, label=label)
        for j in range(len(input_names)):
            axes[len(states) + j].plot(t, u[j], lw=1.2, label=label)
    for k, i in enumerate(states):
        axes[k].set_ylabel(state_names[i])
    for j, name in enumerate(input_names):
        axes[len(states) + j].set_ylabel(f"input {name}")
    for axis in axes:
        axis.set_xlabel("t [s]")
    axes[0].legend(fontsize=7)
    figure.suptitle(title)
    caption = (f"{title}: state components and inputs of every reference "
               + ("(the first 6 states shown)" if len(state_names) > MAX_PANELS else "") + ".")
    return _save(figure, path), caption


def closed_loop_runs(reference, outcome, state_names, input_names, title: str,
                     path: Path) -> tuple[Path, str]:
    """Kept closed-loop runs x_i(t) and u(t) beside the reference (held after t_f)."""
    states = list(range(min(len(state_names), MAX_PANELS)))
    m = reference.num_inputs
    figure, axes = _panels(len(states) + m)
    runs = outcome.trajectories
    alpha = 0.7 if len(runs) <= 20 else max(0.08, 20.0 / len(runs))
    end = max((record.end_time for record in runs), default=reference.t_f)
    t = np.linspace(reference.t0, reference.t_f, 500)
    for record in runs:
        x, u = record.signals[STATE_SIGNAL], record.signals[INPUT_SIGNAL]
        for k, i in enumerate(states):
            axes[k].plot(x.times, x.values[i], color=RUN_COLOR, lw=0.5, alpha=alpha)
        for j in range(m):
            axes[len(states) + j].plot(u.times, u.values[j], color=RUN_COLOR, lw=0.5,
                                       alpha=alpha)
    x_ref, u_ref = reference.x(t), reference.u(t)
    for k, i in enumerate(states):
        axes[k].plot(np.append(t, end), np.append(x_ref[i], x_ref[i, -1]), **REFERENCE_STYLE)
        axes[k].set_ylabel(state_names[i])
    for j in range(m):
        axes[len(states) + j].plot(t, u_ref[j], **REFERENCE_STYLE)
        axes[len(states) + j].set_ylabel(f"input {input_names[j]}")
    for axis in axes:
        axis.axvline(reference.t_f, color="k", ls=":", lw=0.8)
        axis.set_xlabel("t [s]")
    axes[0].legend(fontsize=7)
    figure.suptitle(f"{title}: {len(runs)} of {outcome.num_runs} runs, success "
                    f"{outcome.success_rate:.1%}")
    return _save(figure, path), (f"{title}: closed-loop runs (red, {len(runs)} of "
                                 f"{outcome.num_runs} drawn) and the reference (blue, held at "
                                 "x_f after t_f, dotted line).")


def funnel(reference, estimate, state_names, title: str, path: Path) -> tuple[Path, str]:
    """Sampled region-of-attraction radius r(t') and the funnel x_ref,i(t) +- r(t)."""
    n = min(reference.num_states, MAX_PANELS)
    figure, axes = _panels(n + 1)
    capped = np.isinf(estimate.rejected)
    axes[0].step(estimate.start_times, estimate.radii, where="post", color="tab:purple")
    axes[0].scatter(estimate.start_times, estimate.radii, s=18, color="tab:purple",
                    facecolors=np.where(capped, "none", "tab:purple"))
    axes[0].set_xlabel("t' [s]")
    axes[0].set_ylabel("ball radius |x - x_ref(t')|_2")
    times = np.linspace(reference.t0, reference.t_f, 400)
    x_ref = reference.x(times)
    held = estimate.radii[np.searchsorted(estimate.start_times, times, side="right") - 1]
    for i in range(n):
        axis = axes[i + 1]
        axis.fill_between(times, x_ref[i] - held, x_ref[i] + held, color="tab:purple",
                          alpha=0.2, lw=0, label="x_ref +- r(t)")
        axis.plot(times, x_ref[i], **REFERENCE_STYLE)
        axis.set_xlabel("t [s]")
        axis.set_ylabel(state_names[i])
    axes[1].legend(fontsize=7)
    figure.suptitle(f"{title}: sampled region of attraction")
    return _save(figure, path), (f"{title}: largest ball radius r(t') from which every sample "
                                 "converged (bisection, a sampled estimate, not a certificate; "
                                 "open markers: none failed up to the largest radius tried), "
                                 "and the funnel x_ref(t) +- r(t) per state.")


def abstraction_runs(tube, outcome, state_names, title: str, path: Path) -> tuple[Path, str]:
    """Tube cells and disturbed closed-loop runs in the (x1, x3) and (x2, x4) planes."""
    figure, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    centers = tube.grid.centers(np.flatnonzero(tube.domain))
    goal = tube.grid.centers(np.flatnonzero(tube.goal))
    for axis, (i, j) in zip(axes[:2], ((0, 2), (1, 3)), strict=True):
        axis.scatter(centers[:, i], centers[:, j], s=0.3, c="0.85", label="tube cells")
        axis.scatter(goal[:, i], goal[:, j], s=0.3, c="gold", label="goal cells")
        for k, record in enumerate(outcome.trajectories):
            x = record.signals[STATE_SIGNAL].values
            axis.plot(x[i], x[j], color="tab:green", lw=0.6, alpha=0.6,
                      label="closed loop" if k == 0 else None)
        axis.plot(tube.node_states[:, i], tube.node_states[:, j], "b-", lw=1.2,
                  label="reference")
        axis.set_xlabel(state_names[i])
        axis.set_ylabel(state_names[j])
    axes[0].legend(fontsize=7, markerscale=10)
    for record in outcome.trajectories:
        u = record.signals[INPUT_SIGNAL]
        axes[2].step(u.times - record.start_time, u.values[0], where="post", color="tab:green",
                     lw=0.6, alpha=0.6)
    axes[2].set_xlabel("t - t_start [s]")
    axes[2].set_ylabel("input (held every tau)")
    figure.suptitle(f"{title}: {len(outcome.trajectories)} of {outcome.num_runs} disturbed "
                    f"runs, success {outcome.success_rate:.1%}")
    return _save(figure, path), (f"{title}: tube cells (grey, projected), goal cells (gold), "
                                 "the reference (blue) and disturbed closed-loop runs of the "
                                 "lookup controller from winning cells (green); right: the "
                                 "inputs it held.")
