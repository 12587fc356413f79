"""Chapter 4's replays, recorded once its work is done, from the controllers it saved.

Each case's replay re-simulates one closed loop per disturbance kind with the
saved controller, from x_ref(t0) (the vehicle: from (0.6, 0.6, 0)) if it wins,
under disturbances drawn with the study's seed -- fresh runs of the same closed
loop as the study's Monte-Carlo, not its stored ones, and the caption says so.
"""

from __future__ import annotations

import numpy as np

from diagrams.abcd_loop import AbcdClosedLoopFactory, AbcdJudge, CellRegion, verdict_label
from diagrams.animation import animate_runs, scene_for_plant
from diagrams.disturbance import BoundedDisturbance
from diagrams.monte_carlo import MonteCarloOptions, MonteCarloSamples, run_monte_carlo
from studies.harness.animations import record_safely
from systems.abcd import Controller
from systems.abcd.catalog import setup_case
from systems.executors import InProcessExecutor

CHAPTER4_REPLAYS = (("pendulum_w", ("uniform", "vertex")),
                    ("unicycle_w", ("uniform", "vertex")),
                    ("scots_vehicle", ("none",)))
"""Chapter-4 cases replayed, and the disturbance kinds, one run each (side by side)."""
CHAPTER4_STREAM = 900
"""Seed stream of the replays' disturbances (``StudyConfig.rng``)."""
STEPS_PER_SAMPLE = 10
"""Integration steps per sampling interval of a replayed run (as chapter 4's own runs)."""


def chapter4_animations(result, config) -> None:
    """One replay per case of :data:`CHAPTER4_REPLAYS` from its saved controller."""
    directory = config.study_dir("chapter4")
    for k, (name, kinds) in enumerate(CHAPTER4_REPLAYS):
        path = directory / f"{name}_controller.npz"
        if not path.exists():
            result.notes.append(f"No replay of {name}: the study saved no controller at {path}")
            continue
        controller = Controller.load(path)
        setup = setup_case(name, config.quick)
        runs = [_closed_loop_run(setup, controller, kind, config.rng(CHAPTER4_STREAM + k))
                for kind in kinds]
        labels = [f"w {kind}: {verdict}" for kind, (_, verdict) in zip(kinds, runs, strict=True)]
        start = "x_ref(t0)" if setup.tube is not None else "(0.6, 0.6, 0)"
        caption = (f"{name}: the saved {controller.specification} controller in a new closed-loop "
                   f"run from {start} per disturbance kind (Drake: disturbed plant + lookup "
                   f"controller)")
        record_safely(result, lambda s=setup, r=runs, c=caption, n=name, la=labels: animate_runs(
            scene_for_plant(s.plant, tube=s.tube), [run for run, _ in r],
            directory / f"animation_{n}.html", c, la))


def _closed_loop_run(setup, controller, kind: str, rng: np.random.Generator):
    """One run of the closed loop of ``controller`` from the case's initial state (or, if that
    does not win, a random winning cell), judged by the controller's own criterion."""
    x0 = setup.initial_state[None, :]
    if controller.winning_index(x0)[0] < 0:
        cells = controller.cells[controller.value > 0]
        x0 = controller.grid.centers(rng.choice(cells, size=1))
    end = (float(controller.lookup(x0)[2][0]) + 1.0) * controller.tau
    bound = setup.options.disturbance_bound
    disturbance = None if kind == "none" or bound is None else \
        BoundedDisturbance(bound, controller.tau, kind)
    grid = setup.grid
    domain = np.ones(grid.num_cells, dtype=bool) if setup.domain is None else setup.domain
    judge = AbcdJudge.for_controller(
        controller, CellRegion(grid, domain), CellRegion(grid, setup.target),
        None if setup.avoid is None else CellRegion(grid, setup.avoid))
    samples = MonteCarloSamples(x0, np.zeros(1), np.array([end]),
                                rng.integers(0, 2**31 - 1, size=1))
    options = MonteCarloOptions(workers=1, max_step_size=controller.tau / STEPS_PER_SAMPLE,
                                keep_trajectories=1)
    outcome = run_monte_carlo(AbcdClosedLoopFactory(setup.plant, controller, disturbance),
                              judge, samples, options, executor=InProcessExecutor())
    return outcome.trajectories[0], verdict_label(str(outcome.verdicts[0]),
                                                  outcome.metric("sampled_guarantee_met")[0])
