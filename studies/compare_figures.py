"""Figures of the comparison: every controller's runs over the same tube, one panel each."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from diagrams.records import STATE_SIGNAL

AXES = {"pendulum": ("theta [rad]", "theta_dot [rad/s]"), "unicycle": ("x1 [m]", "x2 [m]")}


def runs_figure(case, panels: dict, directory: Path) -> tuple[Path, str]:
    """One panel per controller: tube cells, reference, vertex-disturbed runs, worst cases.

    ``panels`` maps a controller name to (vertex MonteCarloResult, [worst RunRecord, ...]).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tube = case.tube
    labels = AXES["unicycle" if case.plant.name == "unicycle" else "pendulum"]
    cells = tube.grid.centers(np.flatnonzero(tube.domain))
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 4.4), squeeze=False)
    for ax, (name, (mc, worst)) in zip(axes[0], panels.items(), strict=True):
        ax.scatter(cells[:, 0], cells[:, 1], s=0.2, c="0.85", rasterized=True)
        for k, record in enumerate(mc.trajectories):
            x = record.signals[STATE_SIGNAL].values
            ax.plot(x[0], x[1], color="green", lw=0.5, alpha=0.6,
                    label="vertex w" if k == 0 else None)
        for k, record in enumerate(worst):
            x = record.signals[STATE_SIGNAL].values
            ax.plot(x[0], x[1], color="red", lw=1.2, label="worst w found" if k == 0 else None)
        ax.plot(tube.node_states[:, 0], tube.node_states[:, 1], "b-", lw=1.0, label="reference")
        ax.plot(*tube.node_states[0, :2], "ko", ms=3)
        success = float(np.mean(mc.success))
        ax.set_title(f"{name}: {success:.0%} of {mc.num_runs} succeed (vertex w)", fontsize=9)
        ax.set_xlabel(labels[0])
        ax.set_ylabel(labels[1])
        ax.legend(loc="best", fontsize=6)
    fig.suptitle(f"{case.name}: the same tube, initial states and disturbances", fontsize=10)
    fig.tight_layout()
    path = directory / f"figure_compare_{case.name}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path, (f"{case.name}: tube cells (grey), reference (blue), runs of every controller "
                  "under vertex disturbances (green) and under the worst disturbance found for "
                  "it (red), from the same initial states; black dot x_ref(t0).")
