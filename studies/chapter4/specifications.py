"""Chapter 4 beyond reach-avoid: a sequenced task and a recurrent patrol (Sec. 5.2's outlook).

The paper only considered reachability. Here two specifications given as automata over
named regions (``systems.abcd.specification``) are synthesized on the product of the
abstraction with the automaton (``solve_specification``), their controllers carry the
automaton state (a Drake ``ProductLookupController`` keeps it as discrete state), and the
specification itself is checked independently on sampled runs of the true system
(``verify_specification``: fine RK4 under the disturbance bound, judged from the states
on the regions' boxes) and in Drake closed loops (``SpecificationJudge``: from the logged
trajectory, never from the controller's automaton state). Cases
(``systems.abcd.specification_catalog``): SCOTS's vehicle visiting a waypoint, then its
target, avoiding its 15 obstacles; the same two regions in the other order; the
paper's unicycle patrolling two corners of a floor around an obstacle, for ever, under
bounded disturbances. Each is set beside plain reach-avoid on the same abstraction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from diagrams.abcd_spec_loop import ProductClosedLoopFactory, SpecificationJudge
from diagrams.animation import PlanarVehicleScene, animate_runs
from diagrams.disturbance import BoundedDisturbance
from diagrams.monte_carlo import MonteCarloOptions, MonteCarloSamples, run_monte_carlo
from studies.harness.animations import record_replays, record_safely
from studies.harness.config import StudyConfig
from studies.harness.results import StudyResult, Table
from systems.abcd import (
    Controller,
    ProductController,
    SpecificationVerificationOptions,
    abstract_plant,
    solve_reach,
    solve_specification,
    verify_specification,
)
from systems.abcd.specification_catalog import SpecificationCase, setup_specification_case
from systems.box import Box
from systems.executors import InProcessExecutor

SECTION = "specifications"
CASES = {True: ("vehicle_sequence", "unicycle_patrol"),
         False: ("vehicle_sequence", "vehicle_sequence_reversed", "unicycle_patrol")}
"""Cases run (quick, full); the benchmark ``bench_abcd`` runs them all at full size."""

VERIFY_RUNS = {True: 6, False: 24}
"""Sampled runs of ``verify_specification`` per case (quick, full)."""

LOOP_RUNS = {True: 1, False: 3}
"""Drake closed-loop runs per case and disturbance kind: from the case's start, then random
winning cells (quick, full)."""

VERIFY_OPTIONS = SpecificationVerificationOptions(substeps=4, tolerance_cells=1e-4)
"""Fine RK4 from 4 steps per tau, refined until two resolutions agree to 1e-4 cell widths."""

DISTURBANCE_KINDS = {True: ("vertex",), False: ("uniform", "vertex")}
"""Disturbances of the closed loops of a disturbed case (quick, full)."""

PATROL_ROUNDS = 4
"""A patrol run lasts this many times the promised longest round."""

STEPS_PER_SAMPLE = 10


@dataclass
class _Outcome:
    case: SpecificationCase
    plain: Controller
    plain_seconds: float
    result: object
    controller: ProductController | None
    verification: object = None
    loops: list | None = None


def specification_section(result: StudyResult, config: StudyConfig) -> None:
    """Synthesize, verify and simulate each case; a table, checks, figures and replays."""
    outcomes, solved = [], {}
    names = CASES[config.quick]
    for k, name in enumerate(names):
        outcome = _solve(setup_specification_case(name, config.quick), config, k, solved)
        _checks(result, outcome)
        outcomes.append(outcome)
        config.report("chapter4 specifications", k + 1, len(names))
    result.tables.append(_table(outcomes))
    directory = config.study_dir("chapter4")
    result.figures += [_figure(o, directory) for o in outcomes if o.loops]
    record_replays("chapter4 specifications", result, config,
                   lambda res, cfg: _animations(res, outcomes, directory))


def _solve(case: SpecificationCase, config: StudyConfig, stream: int,
           solved: dict) -> _Outcome:
    """``solved``: the abstraction and plain reach-avoid per plant (the two vehicle cases
    share them: same plant, grid, inputs, tau and obstacles)."""
    if case.plant.name not in solved:
        abstraction = abstract_plant(case.plant, case.grid, case.input_grid, case.options,
                                     avoid=case.avoid)
        plain_result = solve_reach(abstraction, case.baseline_target, avoid=case.avoid)
        solved[case.plant.name] = (abstraction, plain_result)
    abstraction, plain_result = solved[case.plant.name]
    plain = Controller.from_synthesis(abstraction, plain_result)
    synthesis = solve_specification(abstraction, case.specification)
    outcome = _Outcome(case, plain, plain_result.seconds, synthesis, None)
    if synthesis.num_initial_winning == 0:
        return outcome
    controller = ProductController.from_synthesis(abstraction, synthesis)
    controller.save(config.study_dir("chapter4") / f"{case.name}_product_controller.npz")
    outcome.controller = controller
    outcome.verification = verify_specification(
        case.plant, controller, case.specification, VERIFY_RUNS[config.quick], case.disturbance,
        rng=config.rng(240 + stream), options=VERIFY_OPTIONS)
    kinds = ("none",) if case.disturbance is None else DISTURBANCE_KINDS[config.quick]
    outcome.loops = [(kind, _closed_loops(case, controller, kind, config, stream))
                     for kind in kinds]
    return outcome


def _closed_loops(case: SpecificationCase, controller: ProductController, kind: str,
                  config: StudyConfig, stream: int):
    """Drake runs from the case's start (if it wins) and random winning initial cells."""
    rng = config.rng(260 + stream + len(kind))
    count = LOOP_RUNS[config.quick]
    q0 = controller.next_state[controller.initial_state]
    value0 = controller.value[q0, np.arange(controller.cells.size)]
    start = case.initial_state[None, :]
    x0 = [start] if controller.lookup(start, controller.start(start))[2][0] >= 0 else []
    cells = controller.cells[value0 > 0]
    x0.append(controller.grid.centers(rng.choice(cells, size=max(0, count - len(x0)),
                                                 replace=False)))
    x0 = np.vstack(x0)[:max(count, 1)]
    judge = SpecificationJudge.for_controller(controller, case.specification)
    values = controller.lookup(x0, controller.start(x0))[2].astype(float)
    samples = values + 1 if controller.condition == "co_safe" else \
        np.full(len(x0), PATROL_ROUNDS * judge.round_bound)
    disturbance = None if kind == "none" else BoundedDisturbance(case.disturbance,
                                                                 controller.tau, kind)
    runs = MonteCarloSamples(x0, np.zeros(len(x0)), samples * controller.tau,
                             rng.integers(0, 2**31 - 1, size=len(x0)))
    options = MonteCarloOptions(workers=1, max_step_size=controller.tau / STEPS_PER_SAMPLE,
                                keep_trajectories=len(x0))
    return run_monte_carlo(ProductClosedLoopFactory(case.plant, controller, disturbance), judge,
                           runs, options, executor=InProcessExecutor())


def _checks(result: StudyResult, o: _Outcome) -> None:
    name = o.case.name
    if name == "vehicle_sequence_reversed":
        result.check(f"{name}: no initial state wins (the vehicle cannot leave the target's "
                     "dead end at this resolution)", o.result.num_initial_winning == 0,
                     f"{o.result.num_winning} winning product states, none initial")
        return
    x0 = o.case.initial_state[None, :]
    c = o.controller
    wins = c is not None and c.lookup(x0, c.start(x0))[2][0] >= 0
    result.check(f"{name}: the initial state {o.case.initial_state.tolist()} wins", wins,
                 f"{o.result.num_initial_winning} winning initial cells")
    if c is None:
        return
    result.check(f"{name}: verify_specification finds no run that breaks the specification",
                 o.verification.passed, o.verification.summary())
    for kind, mc in o.loops:
        met = mc.metric("guarantee_met")
        result.check(f"{name} (w: {kind}): every Drake closed loop meets the specification, "
                     "judged from its trajectory", bool(np.all(met == 1.0)),
                     f"{int(np.count_nonzero(met == 1.0))} of {mc.num_runs}; acceptances "
                     f"{mc.metric('acceptances').astype(int).tolist()}")


def controller_bytes(controller) -> int:
    """Bytes of a controller's tables (cells, values, inputs, automaton; allowed inputs)."""
    if isinstance(controller, ProductController):
        arrays = (controller.cells, controller.next_state, controller.value,
                  controller.input_index)
    else:
        arrays = (controller.cells, controller.value, controller.input_index)
    return int(sum(a.nbytes for a in arrays))


def _table(outcomes: list[_Outcome]) -> Table:
    rows = []
    for o in outcomes:
        v = o.verification
        runs = sum(mc.num_runs for _, mc in o.loops) if o.loops else 0
        met = sum(int(np.count_nonzero(mc.metric("guarantee_met") == 1.0))
                  for _, mc in o.loops) if o.loops else 0
        rows.append([o.case.name, o.case.specification.description,
                     o.case.specification.num_states, o.result.num_initial_winning,
                     o.plain.num_winning, o.result.seconds, o.plain_seconds,
                     controller_bytes(o.controller) / 1e3 if o.controller else 0.0,
                     "none wins" if v is None else v.summary(),
                     f"{met} of {runs}" if runs else "-"])
    return Table(
        "Specifications beyond reach-avoid: product synthesis beside plain reach-avoid on the "
        "same abstraction",
        ["case", "specification", "automaton states", "winning initial cells",
         "plain reach-avoid winning cells", "product synthesis s", "plain synthesis s",
         "controller kB", "independent check of the specification", "Drake runs meeting it"],
        rows, note="Winning initial cells: x0 whose product state (delta(q_init, L(x0)), x0) "
                   "wins. The plain reach-avoid controller reaches the vehicle's target (the "
                   "patrol's region B). Controller kB: cells, automaton successors, values "
                   "and inputs (the plain one: cells, values, inputs). The independent check "
                   "integrates the true disturbed dynamics over whole runs and reads the "
                   "regions visited from the states, on the regions' boxes.")


def _scene(o: _Outcome) -> PlanarVehicleScene:
    case = o.case
    flat = np.flatnonzero(np.logical_or.reduce([r.cell_mask(case.grid)
                                                for r in case.specification.regions]))
    floor = case.grid.covered_box
    return PlanarVehicleScene(obstacles=tuple(_finite(b, floor) for b in case.obstacles),
                              workspace=floor, region_points=case.grid.centers(flat),
                              description=f"{case.name}: {case.specification.description}")


def _finite(box: Box, floor: Box) -> Box:
    return Box(np.maximum(box.lower, floor.lower), np.minimum(box.upper, floor.upper))


def _figure(o: _Outcome, directory):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    fig, ax = plt.subplots(figsize=(6, 6))
    for box in o.case.obstacles:
        ax.add_patch(Rectangle((box.lower[0], box.lower[1]), box.upper[0] - box.lower[0],
                               box.upper[1] - box.lower[1], color="0.4"))
    colors = ("tab:blue", "gold", "tab:purple")
    for region, color in zip(o.case.specification.regions, colors, strict=False):
        for box in region.boxes:
            ax.add_patch(Rectangle((box.lower[0], box.lower[1]), box.upper[0] - box.lower[0],
                                   box.upper[1] - box.lower[1], color=color, alpha=0.6,
                                   label=region.name))
    for _, mc in o.loops:
        for k, record in enumerate(mc.trajectories):
            x = record.signals["state"].values
            ax.plot(x[0], x[1], lw=1.0 if k == 0 else 0.5, color="red" if k == 0 else "green")
    floor = o.case.grid.covered_box
    ax.set_xlim(floor.lower[0], floor.upper[0])
    ax.set_ylim(floor.lower[1], floor.upper[1])
    ax.set_aspect("equal")
    ax.set_title(f"{o.case.name}: {o.case.specification.description}", fontsize=9)
    ax.legend(loc="upper right", fontsize=7)
    path = directory / f"figure_{o.case.name}.png"
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path, (f"{o.case.name}: Drake closed loops of the automaton-carrying controller "
                  "(red: from the case's start; green: from random winning cells), regions "
                  "coloured, obstacles grey.")


def _animations(result: StudyResult, outcomes: list[_Outcome], directory) -> None:
    for o in outcomes:
        if not o.loops:
            continue
        records = [mc.trajectories[0] for _, mc in o.loops]
        labels = [f"w {kind}: {mc.verdicts[0]}" for kind, mc in o.loops]
        caption = (f"{o.case.name}: {o.case.specification.description}; the Drake closed loop "
                   "of the product lookup controller (it keeps the automaton state)")
        record_safely(result, lambda o=o, r=records, c=caption, la=labels: animate_runs(
            _scene(o), r, directory / f"animation_{o.case.name}.html", c, la))
