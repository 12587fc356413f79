"""Chapter 4: abstraction-based control in a tube around a reference (paper Section 4.3).

Cases (defined once in ``studies.bench_abcd``): the pendulum in a tube around
the final 0.95 s of the chapter-2 swing-up reference, the unicycle in a tube
around the straight reference, each without and with disturbance, and SCOTS
v0.2's vehicle example (reach-avoid). Each case's abstraction and synthesis
run in a fresh process (so peak memory is per case) and save the controller;
this process reloads it (the .npz round trip) and simulates the Drake closed
loop -- disturbed plant, lookup controller, bounded disturbance -- from many
winning cells with the Monte-Carlo runner. Checks: the reference's initial
state wins, and every run stays in the tube (at the sampling instants) and
reaches the goal within V(x0) samples.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from studies.bench_abcd import PAPER, case_names, run_case_in_subprocess, setup_case
from studies.common import StudyConfig, StudyResult, Table, study_main

NAME = "chapter4"
TITLE = "Chapter 4: abstraction-based control design in a tube (pendulum, unicycle, SCOTS vehicle)"

MC_RUNS = {True: 12, False: 200}
"""Closed-loop runs per case from random winning cells (quick, full)."""


@dataclass(frozen=True)
class _ClosedLoopCase:
    name: str
    disturbance_bound: np.ndarray | None


def run(config: StudyConfig) -> StudyResult:
    from systems.abcd import Controller

    result = StudyResult(NAME, TITLE)
    directory = config.study_dir(NAME)
    rows, mc_rows, loops = [], [], {}
    names = [n for n in case_names(config.quick) if n != "scots_vehicle_full_rk4"]
    for i, name in enumerate(names):
        path = directory / f"{name}_controller.npz"
        record = run_case_in_subprocess(name, config.quick, directory / "runs", path)
        controller = Controller.load(path)
        setup = setup_case(name, config.quick)
        paper = PAPER[name]
        rows.append([name, record["cells"], record["inputs"], record["transitions"],
                     record["abstraction_s"], paper["abstraction_s"], record["synthesis_s"],
                     paper["synthesis_s"],
                     (record["abstraction_s"] + record["synthesis_s"])
                     / (paper["abstraction_s"] + paper["synthesis_s"]),
                     record["peak_rss_mb"], paper["ram_gb"] * 1024, record["winning_cells"],
                     record["initial_winning"], record["note"]])
        _headline(result, name, record, paper)
        if setup.tube is not None:
            result.check(f"{name}: the reference's initial state wins", record["initial_winning"],
                         f"V = {record['initial_value']}")
        elif not config.quick:
            result.check(f"{name}: SCOTS's counts (91,035 cells, 49 inputs, 35.8 M transitions)",
                         (record["cells"], record["inputs"]) == (91035, 49)
                         and round(record["transitions"] / 1e5) == 358,
                         f"{record['transitions']} transitions")
        if not np.any(controller.value > 0):
            result.check(f"{name}: some cell outside the goal wins", False,
                         f"{controller.num_winning} winning cells, all in the goal")
            continue
        kinds = ["none"] if setup.options.disturbance_bound is None else ["uniform", "vertex"]
        for kind in kinds:
            mc = _monte_carlo(setup, controller, config, 10 * i + len(kind), kind)
            loops.setdefault(name, (setup, controller, mc))
            mc_rows.append([name, kind, mc.num_runs, mc.success_rate,
                            int(np.nansum(mc.metric("samples_outside_domain"))),
                            int(np.nansum(mc.metric("samples_in_avoid"))),
                            float(np.nanmax(mc.metric("goal_sample"))),
                            int(np.nansum(mc.metric("steps_outside_domain"))), mc.wall_s])
            where = "stays in the tube" if setup.tube is not None else "never meets an obstacle"
            result.check(f"{name} (w: {kind}): every closed-loop run {where} and reaches the "
                         "goal", mc.success_rate == 1.0, f"{mc.success_rate:.3f} of {mc.num_runs}")
        config.report("chapter4 cases", i + 1, len(names))
    result.tables.append(Table(
        "Abstraction and synthesis per case, beside the paper (GAMARA) and SCOTS",
        ["case", "cells", "inputs", "transitions", "abstraction s", "paper abstraction s",
         "synthesis s", "paper synthesis s", "time ratio", "peak RSS MB", "paper MB",
         "winning cells", "initial wins", "note"], rows,
        note="Paper: CPU seconds and RAM of GAMARA (Xeon 2.4 GHz); scots_vehicle: SCOTS v0.2 "
             "measured on this machine. Our peak RSS includes the interpreter and Drake."))
    result.tables.append(Table(
        "Closed-loop Monte-Carlo from random winning cells (Drake: disturbed plant + lookup "
        "controller)",
        ["case", "disturbance", "runs", "success rate", "samples outside domain",
         "samples in avoid set", "max goal sample", "integration steps outside domain",
         "wall s"], mc_rows,
        note="The first run starts at x_ref(t0) (SCOTS vehicle: (0.6, 0.6, 0)) if it wins, the "
             "others at centres of random winning cells. The guarantee holds at the sampling "
             "instants; integration steps between samples are reported only."))
    result.figures += _figures(loops, directory)
    return result


HEADLINE_LABELS = {
    "pendulum": "pendulum tube, w = 0 (GAMARA, Sec. 4.3.1)",
    "pendulum_w": "pendulum tube, |w| <= (0.01, 0.01) (GAMARA)",
    "unicycle": "unicycle tube, w = 0 (GAMARA, Sec. 4.3.2)",
    "unicycle_w": "unicycle tube, |w| <= (0, 0.025, 0.025) (GAMARA)",
    "scots_vehicle": "SCOTS v0.2 vehicle, reach-avoid (SCOTS, this machine)",
}


def _headline(result: StudyResult, name: str, record: dict, paper: dict) -> None:
    label = HEADLINE_LABELS[name]
    result.compare(label, "abstraction + synthesis s",
                   paper["abstraction_s"] + paper["synthesis_s"],
                   record["abstraction_s"] + record["synthesis_s"])
    if np.isfinite(paper["ram_gb"]):
        result.compare(label, "peak memory MB (ours: whole process, ~125 MB is Python + Drake)",
                       paper["ram_gb"] * 1024, record["peak_rss_mb"])


def _monte_carlo(setup, controller, config: StudyConfig, stream: int, kind: str):
    """Closed-loop runs from x_ref(t0) and random winning cells; w "none", "uniform", "vertex"."""
    from diagrams.abcd_loop import AbcdClosedLoopFactory, AbcdJudge, CellRegion
    from diagrams.disturbance import BoundedDisturbance
    from diagrams.monte_carlo import MonteCarloOptions, MonteCarloSamples, run_monte_carlo

    rng = config.rng(100 + stream)
    w = setup.options.disturbance_bound
    disturbance = None if kind == "none" else BoundedDisturbance(w, controller.tau, kind)
    count = MC_RUNS[config.quick]
    cells = controller.cells[controller.value > 0]
    chosen = np.sort(rng.choice(cells, size=min(count - 1, cells.size), replace=False))
    starts = [controller.grid.centers(chosen)]
    if controller.winning_index(setup.initial_state[None, :])[0] >= 0:
        starts.insert(0, setup.initial_state[None, :])
    x0 = np.vstack(starts)
    values = controller.lookup(x0)[2]
    end = (values.astype(float) + 1.0) * controller.tau
    samples = MonteCarloSamples(x0, np.zeros(len(x0)), end,
                                rng.integers(0, 2**31 - 1, size=len(x0)))
    factory = AbcdClosedLoopFactory(setup.plant,
                                    controller, disturbance)
    grid = setup.grid
    domain = np.ones(grid.num_cells, dtype=bool) if setup.domain is None else setup.domain
    judge = AbcdJudge(controller.tau, CellRegion(grid, domain), CellRegion(grid, setup.target),
                      None if setup.avoid is None else CellRegion(grid, setup.avoid))
    options = MonteCarloOptions(workers=2, chunk_size=max(1, len(x0) // 4),
                                max_step_size=controller.tau / 4, keep_trajectories=len(x0))
    return run_monte_carlo(factory, judge, samples, options, config.progress,
                           f"{setup.name} closed loop", executor=config.executor)


def _figures(loops: dict, directory) -> list:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figures = []
    for system, labels in (("pendulum", ("theta [rad]", "theta_dot [rad/s]")),
                           ("unicycle", ("x1 [m]", "x2 [m]"))):
        cases = [(n, loops[n]) for n in (system, f"{system}_w")
                 if n in loops and loops[n][0].tube is not None]
        if not cases:
            continue
        fig, axes = plt.subplots(1, len(cases), figsize=(6 * len(cases), 5), squeeze=False)
        for ax, (name, (setup, _, mc)) in zip(axes[0], cases, strict=True):
            tube = setup.tube
            centers = tube.grid.centers(np.flatnonzero(tube.domain))
            ax.scatter(centers[:, 0], centers[:, 1], s=0.2, c="0.85", label="tube cells")
            ref = tube.node_states
            for k, record in enumerate(mc.trajectories):
                x = record.signals["state"].values
                ax.plot(x[0], x[1], color="red" if k == 0 else "green", lw=1.5 if k == 0 else 0.4,
                        alpha=1.0 if k == 0 else 0.5,
                        label="from x_ref(t0)" if k == 0 else ("from winning cells" if k == 1
                                                             else None))
            ax.plot(ref[:, 0], ref[:, 1], "b-", lw=1.2, label="reference")
            ax.set_title(f"{name}: {mc.num_runs} closed-loop runs")
            ax.set_xlabel(labels[0])
            ax.set_ylabel(labels[1])
            if system == "unicycle":
                ax.set_aspect("auto")
            ax.legend(loc="best", fontsize=7)
        number = "4.2" if system == "pendulum" else "4.3"
        path = directory / f"figure_{number.replace('.', '_')}_{system}.png"
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)
        figures.append((path, f"Like Figure {number}: reference (blue), tube cells (grey), "
                              "closed loop from x_ref(t0) (red) and from random winning cells "
                              "(green); left without, right with disturbance."))
    if "scots_vehicle" in loops:
        figures.append(_vehicle_figure(loops["scots_vehicle"], directory, plt))
    return figures


def _vehicle_figure(loop, directory, plt):
    from matplotlib.patches import Rectangle

    from systems.plants.scots_vehicle import SCOTS_VEHICLE_OBSTACLES, SCOTS_VEHICLE_TARGET

    _, _, mc = loop
    fig, ax = plt.subplots(figsize=(6, 6))
    for x_lo, x_hi, y_lo, y_hi in SCOTS_VEHICLE_OBSTACLES:
        ax.add_patch(Rectangle((x_lo, y_lo), x_hi - x_lo, y_hi - y_lo, color="0.4"))
    t = SCOTS_VEHICLE_TARGET
    ax.add_patch(Rectangle((t.lower[0], t.lower[1]), t.upper[0] - t.lower[0],
                           t.upper[1] - t.lower[1], color="gold", label="target"))
    for k, record in enumerate(mc.trajectories[:40]):
        x = record.signals["state"].values
        ax.plot(x[0], x[1], color="red" if k == 0 else "green", lw=1.2 if k == 0 else 0.5)
    ax.set_xlim(0, 10)
    ax.set_ylim(0, 10)
    ax.set_aspect("equal")
    ax.set_title(f"SCOTS vehicle, reach-avoid: {min(40, mc.num_runs)} of {mc.num_runs} runs")
    ax.legend(loc="upper left", fontsize=7)
    path = directory / "figure_scots_vehicle.png"
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path, ("SCOTS v0.2's vehicle example: obstacles (grey), target (gold), closed loop "
                  "from (0.6, 0.6, 0) (red) and from random winning cells (green).")


def main(argv: Sequence[str] | None = None) -> int:
    return study_main(NAME, TITLE, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
