"""Meshcat replays of the studies' closed loops, for the report (which links them).

Studies that hold their runs record them themselves with
``diagrams.animation.animate_runs`` and append the result to
``StudyResult.animations`` (chapter 3 does). For a study that keeps its
closed loops only on disk, :func:`report_animations` records them after the
study has run (``run_study`` calls it): chapter 4 saves each case's
controller, so its replays re-simulate one closed loop per disturbance kind
with the saved controller, from x_ref(t0) (the vehicle: from (0.6, 0.6, 0))
if it wins, under disturbances drawn with the study's seed -- fresh runs of
the same closed loop as the study's Monte-Carlo, not its stored ones, and the
caption says so.

An animation that cannot be recorded because Meshcat cannot start
(``VisualizerStartError``: no free port) is a note in the result; any other
error is a failed check, since it is a bug.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import numpy as np

from systems.errors import VisualizerStartError

_log = logging.getLogger(__name__)

CHAPTER4_REPLAYS = (("pendulum_w", ("uniform", "vertex")),
                    ("unicycle_w", ("uniform", "vertex")),
                    ("scots_vehicle", ("none",)))
"""Chapter-4 cases replayed, and the disturbance kinds, one run each (side by side)."""
CHAPTER4_STREAM = 900
"""Seed stream of the replays' disturbances (``StudyConfig.rng``)."""
STEPS_PER_SAMPLE = 10
"""Integration steps per sampling interval of a replayed run (as chapter 4's own runs)."""


def record_safely(result, record: Callable[[], object]) -> None:
    """``result.animations.append(record())``; a Meshcat that cannot start is a note."""
    try:
        result.animations.append(record())
    except VisualizerStartError as error:
        _log.warning("animation not recorded: %s", error)
        result.notes.append(f"An animation was not recorded: {error}")


def report_animations(name: str, result, config) -> None:
    """Record the replays of study ``name`` (if it has report-side ones) into ``result``."""
    recorder = REPORT_SIDE.get(name)
    if recorder is None:
        return
    try:
        recorder(result, config)
    except VisualizerStartError as error:
        _log.warning("%s: animations not recorded: %s", name, error)
        result.notes.append(f"Animations were not recorded: {error}")
    except Exception as error:  # a bug in the replay: flag it, keep the study's own results
        _log.exception("%s: recording the animations failed", name)
        result.check("animations of the closed loops recorded", False,
                     f"{type(error).__name__}: {error}")


def chapter4_animations(result, config) -> None:
    """One replay per case of :data:`CHAPTER4_REPLAYS` from its saved controller."""
    from diagrams.animation import animate_runs
    from diagrams.animation_scenes import scene_for_plant
    from systems.abcd import Controller
    from systems.abcd.catalog import setup_case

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
    from diagrams.abcd_loop import AbcdClosedLoopFactory, AbcdJudge, CellRegion
    from diagrams.disturbance import BoundedDisturbance
    from diagrams.executors import InProcessExecutor
    from diagrams.monte_carlo import MonteCarloOptions, MonteCarloSamples, run_monte_carlo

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
    return outcome.trajectories[0], str(outcome.verdicts[0])


REPORT_SIDE: dict[str, Callable] = {"chapter4": chapter4_animations}
"""Studies whose replays are recorded after they ran (from what they saved)."""
