"""Figures of the comparison: every controller's runs over the same tube, one panel each.

A 2-D state is drawn in its plane; the cart-pole's 4-D state as two
projections, one row each: (theta, theta_dot) and (p, p_dot). A projection
of the tube cells holds the projection of every run that stays in the tube,
but a run drawn inside it may still have left the 4-D tube: the verdicts are
the tables', not the picture's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from diagrams.monte_carlo.records import STATE_SIGNAL

PLANES = {
    "pendulum": ((0, 1, "theta [rad]", "theta_dot [rad/s]"),),
    "unicycle": ((0, 1, "x1 [m]", "x2 [m]"),),
    "cart_pole_sdf": ((1, 3, "theta [rad]", "theta_dot [rad/s]"),
                      (0, 2, "p [m]", "p_dot [m/s]")),
}
"""Per plant name: the (i, j, x label, y label) planes drawn, one row of panels each."""


def runs_figure(case, panels: dict, directory: Path) -> tuple[Path, str]:
    """One panel per controller and plane: tube cells, reference, vertex-disturbed and worst runs.

    ``panels`` maps a controller name to (vertex MonteCarloResult, [worst RunRecord, ...]).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    planes = PLANES[case.plant.name]
    cells = case.tube.grid.centers(np.flatnonzero(case.tube.domain))
    fig, axes = plt.subplots(len(planes), len(panels), figsize=(4.2 * len(panels),
                                                                4.2 * len(planes)), squeeze=False)
    for row, plane in zip(axes, planes, strict=True):
        projected = np.unique(cells[:, plane[:2]], axis=0)
        for ax, (name, (mc, worst)) in zip(row, panels.items(), strict=True):
            _panel(ax, case, plane, projected, mc, worst)
            ax.set_title(f"{name}: {float(np.mean(mc.success)):.0%} of {mc.num_runs} succeed "
                         "(vertex w)", fontsize=9)
    projection = " (projections of the 4-D tube and runs)" if len(planes) > 1 else ""
    fig.suptitle(f"{case.name}: the same tube, initial states and disturbances{projection}",
                 fontsize=10)
    fig.tight_layout()
    path = directory / f"figure_compare_{case.name}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path, (f"{case.name}: tube cells (grey), reference (blue), runs of every controller "
                  "under vertex disturbances (green) and under the worst disturbance found for "
                  "it (red), from the same initial states; black dot x_ref(t0)"
                  + (". Projections: a run drawn inside the grey cells may still leave the 4-D "
                     "tube (the tables judge in 4-D)." if projection else "."))


def _panel(ax, case, plane, projected, mc, worst) -> None:
    i, j, x_label, y_label = plane
    nodes = case.tube.node_states
    ax.scatter(projected[:, 0], projected[:, 1], s=0.2, c="0.85", rasterized=True)
    for k, record in enumerate(mc.trajectories):
        x = record.signals[STATE_SIGNAL].values
        ax.plot(x[i], x[j], color="green", lw=0.5, alpha=0.6,
                label="vertex w" if k == 0 else None)
    for k, record in enumerate(worst):
        x = record.signals[STATE_SIGNAL].values
        ax.plot(x[i], x[j], color="red", lw=1.2, label="worst w found" if k == 0 else None)
    ax.plot(nodes[:, i], nodes[:, j], "b-", lw=1.0, label="reference")
    ax.plot(nodes[0, i], nodes[0, j], "ko", ms=3)
    ax.set_xlabel(x_label)
    ax.set_ylabel(y_label)
    ax.legend(loc="best", fontsize=6)
