"""Chapter 4: abstraction-based control in a tube around a reference (paper Section 4.3).

Cases (defined once in ``studies.bench.abcd``): the pendulum in a tube around
the final 0.95 s of the chapter-2 swing-up reference, the unicycle in a tube
around the straight reference, each without and with disturbance, and SCOTS
v0.2's vehicle example (reach-avoid); the disturbed tubes and the vehicle
again with ``inter_sample=True`` (the avoid set and the domain hold between
samples too). Each case's abstraction and synthesis run in a fresh process
(so peak memory is per case), are checked by ``verify_controller`` (fine
simulation of the true dynamics, independent of the abstraction) and save
the controller; this process reloads it (the .npz round trip) and simulates
the Drake closed loop -- disturbed plant, lookup controller, bounded
disturbance -- from many winning cells with the Monte-Carlo runner, logging
every integration step (at most tau / 20 apart) to measure what happens
between samples. Checks: the reference's initial state wins, the
verification finds no violation, and every run meets its controller's
guarantee (``Controller.guarantee``): the specification at the samples, and
for the between-samples cases also between them. The tables give both
verdicts: "success (continuous time)" is the Monte-Carlo verdict (no logged
state in an obstacle or outside the domain, at the samples or between them),
"sampled guarantee met" the criterion at t = k tau alone. A reach-and-stay
controller on the disturbed pendulum shows what a reach controller does not
promise: staying in the goal. Beyond reach-avoid (``specifications``): a sequenced task
of the vehicle and a recurrent patrol of the unicycle, specified as automata over regions,
synthesized on the product abstraction and checked on the specification itself.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from diagrams.abcd_loop import AbcdClosedLoopFactory, AbcdJudge, CellRegion
from diagrams.disturbance import BoundedDisturbance
from diagrams.monte_carlo import MonteCarloOptions, MonteCarloSamples, run_monte_carlo
from studies.chapter4.animations import chapter4_animations
from studies.chapter4.specifications import specification_section
from studies.harness.abcd_case_run import run_case_in_subprocess
from studies.harness.animations import record_replays
from studies.harness.cli import study_main
from studies.harness.config import StudyConfig
from studies.harness.results import StudyResult, Table, split_table
from systems.abcd import Abstraction, Controller, SynthesisOptions, solve_reach_stay
from systems.abcd.catalog import INTER_CASES, INTER_SUFFIX, case_names, paper_figures, setup_case
from systems.executors import scheduler_address
from systems.plants.scots_vehicle import SCOTS_VEHICLE_OBSTACLES, SCOTS_VEHICLE_TARGET

NAME = "chapter4"
TITLE = "Chapter 4: abstraction-based control design in a tube (pendulum, unicycle, SCOTS vehicle)"

MC_RUNS = {True: 12, False: 200}
"""Closed-loop runs per case from random winning cells (quick, full)."""

STEPS_PER_SAMPLE = 10
"""The Monte-Carlo runs' max_step_size is tau / STEPS_PER_SAMPLE: the density of the
between-samples check (every integration step is logged and judged)."""

MC_STEPS_OUTSIDE = 8
"""Column of "steps outside domain" in a Monte-Carlo row (``_mc_row``); "in avoid" follows."""

STAY_CASE = "pendulum_w"
STAY_EXTRA_SAMPLES = 100
"""Reach-and-stay demonstration: runs last V(x0) + this many samples."""

STAY_RUNS = {True: 12, False: 100}
"""Runs per controller of the reach-and-stay demonstration (quick, full)."""


@dataclass(frozen=True)
class _Case:
    """One case's record, reloaded controller and setup."""

    name: str
    record: dict
    controller: object
    setup: object


def run(config: StudyConfig) -> StudyResult:
    result = StudyResult(NAME, TITLE)
    result.summary = (
        "Abstraction-based control in a tube around a reference (paper Section 4.3): the "
        "pendulum and the unicycle, without and with disturbance, and SCOTS's vehicle. "
        "Measured: abstraction and synthesis cost beside the paper and SCOTS, winning cells, "
        "and disturbed Drake closed loops from winning cells; judged by the independent "
        "verification and by every run meeting its controller's guarantee, at the samples "
        "and, where claimed, between them.")
    directory = config.study_dir(NAME)
    rows, mc_rows, loops, between = [], [], {}, {}
    names = [n for n in case_names(config.quick) if n != "scots_vehicle_full_rk4"]
    for i, name in enumerate(names):
        path = directory / f"{name}_controller.npz"
        abstraction_path = directory / f"{name}_abstraction.npz" if name == STAY_CASE else None
        record = run_case_in_subprocess(name, config.quick, directory / "runs", path,
                                        abstraction_path, config.seed,
                                        scheduler=scheduler_address(config.executor))
        case = _Case(name, record, Controller.load(path), setup_case(name, config.quick))
        rows.append(_case_row(case))
        _case_checks(result, case, config.quick)
        if name in HEADLINE_LABELS:
            _headline(result, name, record, paper_figures(name))
        between.setdefault(name.removesuffix(INTER_SUFFIX), {})[
            name.endswith(INTER_SUFFIX)] = case
        if not np.any(case.controller.value > 0):
            result.check(f"{name}: some cell outside the goal wins",
                         name.endswith(INTER_SUFFIX),
                         f"{case.controller.num_winning} winning cells, all in the goal")
            continue
        kinds = ["none"] if case.setup.options.disturbance_bound is None else ["uniform",
                                                                               "vertex"]
        for kind in kinds:
            mc = _monte_carlo(case, config, 10 * i + len(kind), kind)
            loops.setdefault(name, (case.setup, case.controller, mc))
            mc_rows.append(_mc_row(name, kind, mc))
            _guarantee_check(result, f"{name} (w: {kind})", case, mc)
        config.report("chapter4 cases", i + 1, len(names))
    result.tables += [*_cases_table(rows), *_mc_table(mc_rows),
                      *_between_table(between, mc_rows)]
    result.tables.append(_stay_table(result, directory, config))
    result.figures += _figures(loops, directory)
    record_replays(NAME, result, config, chapter4_animations)
    specification_section(result, config)
    return result


def _guarantee_check(result: StudyResult, label: str, case: _Case, mc) -> None:
    """Every run meets the guarantee its controller claims (sampled or continuous time)."""
    where = "stays in the tube" if case.setup.tube is not None else "never meets an obstacle"
    controller = case.controller
    met = mc.metric("guarantee_met")
    result.check(f"{label}: every closed-loop run {where} and reaches the goal, "
                 f"{controller.guarantee_text}", bool(np.all(met == 1.0)),
                 f"guarantee met in {int(np.count_nonzero(met == 1.0))} of {mc.num_runs} runs; "
                 f"success (continuous time) {mc.success_rate:.3f}")


def _case_row(case: _Case) -> list:
    record, paper = case.record, paper_figures(case.name)
    total = record["abstraction_s"] + record["synthesis_s"]
    return [case.name, record["cells"], record["inputs"], record["transitions"],
            record["bytes_per_transition"], record["abstraction_s"], paper["abstraction_s"],
            record["synthesis_s"], paper["synthesis_s"],
            total / (paper["abstraction_s"] + paper["synthesis_s"]), record["peak_rss_mb"],
            paper["ram_gb"] * 1024, record["winning_cells"], record["winning_cells_scots"],
            record["initial_winning"], record["verification"]["summary"], record["note"]]


def _case_checks(result: StudyResult, case: _Case, quick: bool) -> None:
    record, name = case.record, case.name
    verification = record["verification"]
    result.check(f"{name}: verify_controller finds no violation",
                 verification["violations"] == 0 and verification["samples"] > 0,
                 verification["summary"])
    if case.setup.tube is not None and not name.endswith(INTER_SUFFIX):
        result.check(f"{name}: the reference's initial state wins", record["initial_winning"],
                     f"V = {record['initial_value']}")
    if record.get("diagnostics"):
        result.notes.append(f"{name}: the initial state does not win; diagnose_synthesis says: "
                            + record["diagnostics"].replace("\n", "; "))
    elif name == "scots_vehicle" and not quick:
        result.check(f"{name}: SCOTS's counts (91,035 cells, 49 inputs, 35.8 M transitions)",
                     (record["cells"], record["inputs"]) == (91035, 49)
                     and round(record["transitions"] / 1e5) == 358,
                     f"{record['transitions']} transitions")


CASE_PARTS = [
    ("size and result", ["cells", "inputs", "transitions", "winning cells (with target)",
                         "winning cells (SCOTS: without target)", "initial wins",
                         "verification", "note"]),
    ("cost beside the paper and SCOTS", ["bytes / transition", "abstraction s",
                                         "paper abstraction s", "synthesis s",
                                         "paper synthesis s", "time ratio", "peak RSS MB",
                                         "paper MB"]),
]
"""The per-case table's columns after ``case`` as two tables."""


def _cases_table(rows: list) -> list[Table]:
    return split_table(
        "Abstraction and synthesis per case, beside the paper (GAMARA) and SCOTS",
        ["case", "cells", "inputs", "transitions", "bytes / transition", "abstraction s",
         "paper abstraction s", "synthesis s", "paper synthesis s", "time ratio",
         "peak RSS MB", "paper MB", "winning cells (with target)",
         "winning cells (SCOTS: without target)", "initial wins", "verification", "note"], rows,
        ["case"], CASE_PARTS,
        note="Paper: CPU seconds and RAM of GAMARA (Xeon 2.4 GHz); scots_vehicle: SCOTS v0.2 "
             "measured on this machine. Our peak RSS includes the interpreter and Drake. "
             "Winning cells: the paper's fixed point counts the target cells, SCOTS's "
             "WinningDomain::get_size does not. Verification: verify_controller integrates the "
             "true dynamics with a fine RK4 (refined until two resolutions agree to 1e-6 cell "
             "widths) under random and vertex disturbances from points inside and on the "
             "corners of winning cells, and counts successors outside the winning set, without "
             "a lower value, or in the avoid set ('between samples checked': also every "
             "integration state). _inter cases: AbstractionOptions(inter_sample=True).")


def _mc_row(name: str, kind: str, mc) -> list:
    return [name, kind, mc.num_runs, mc.success_rate,
            float(np.nanmean(mc.metric("sampled_guarantee_met"))),
            int(np.nansum(mc.metric("samples_outside_domain"))),
            int(np.nansum(mc.metric("samples_in_avoid"))),
            float(np.nanmax(mc.metric("goal_sample"))),
            int(np.nansum(mc.metric("steps_outside_domain"))),
            int(np.nansum(mc.metric("steps_in_avoid"))),
            int(np.nansum(mc.metric("logged_states"))),
            float(np.nanmax(mc.metric("largest_gap_s"))), mc.wall_s]


MC_PARTS = [
    ("the verdicts at the samples", ["runs", "success (continuous time)",
                                     "sampled guarantee met (t = k tau)",
                                     "samples outside domain", "samples in avoid set",
                                     "max goal sample"]),
    ("between samples", ["steps outside domain (between samples)",
                         "steps in avoid set (between samples)", "states checked",
                         "largest step s", "wall s"]),
]
"""The Monte-Carlo table's columns after case and disturbance as two tables."""


def _mc_table(rows: list) -> list[Table]:
    return split_table(
        "Closed-loop Monte-Carlo from random winning cells (Drake: disturbed plant + lookup "
        "controller)",
        ["case", "disturbance", "runs", "success (continuous time)",
         "sampled guarantee met (t = k tau)", "samples outside domain",
         "samples in avoid set", "max goal sample", "steps outside domain (between samples)",
         "steps in avoid set (between samples)", "states checked", "largest step s",
         "wall s"], rows, ["case", "disturbance"], MC_PARTS,
        note="The first run starts at x_ref(t0) (SCOTS vehicle: (0.6, 0.6, 0)) if it wins, the "
             "others at centres of random winning cells; each lasts V(x0) + 1 samples. A reach "
             "controller is judged up to its first goal sample (it promises nothing after). "
             f"Every integration step is logged (max step tau / {STEPS_PER_SAMPLE}, 'largest "
             "step s') and checked between samples. Success (continuous time): the "
             "specification at the samples and no logged state outside the domain or in the "
             "avoid set; sampled guarantee met: the specification at t = k tau alone, which "
             "is all a controller without _inter guarantees (Controller.guarantee "
             "'sampled'). The _inter controllers guarantee both.")


def _between_table(between: dict, mc_rows: list) -> list[Table]:
    """Winning cells and measured between-samples violations without and with the option."""
    rows = []
    for base in INTER_CASES:
        pair = between.get(base, {})
        if len(pair) != 2:
            continue
        steps = {flag: [r for r in mc_rows if r[0] == base + (INTER_SUFFIX if flag else "")]
                 for flag in (False, True)}
        row = [base]
        for flag in (False, True):
            case = pair[flag]
            runs = sum(r[2] for r in steps[flag])
            row += [case.record["winning_cells"], case.record["initial_winning"], runs,
                    sum(r[MC_STEPS_OUTSIDE] for r in steps[flag]),
                    sum(r[MC_STEPS_OUTSIDE + 1] for r in steps[flag]),
                    case.record["verification"].get("between_samples_violations", 0)]
        rows.append(row)
    columns = ["case"]
    for label in ("without", "with"):
        columns += [f"winning cells ({label})", f"initial wins ({label})", f"runs ({label})",
                    f"steps outside domain ({label})", f"steps in avoid set ({label})",
                    f"verification: states between samples outside/avoid ({label})"]
    return split_table(
        "Guarantees between samples: AbstractionOptions(inter_sample=True) versus the sampled "
        "guarantee", columns, rows, ["case"],
        [(f"{label} the option", columns[1 + 6 * k:7 + 6 * k])
         for k, label in enumerate(("without", "with"))],
        note="'with': each (cell, input) pair whose reach set over [0, tau] (the RK4 substep "
             "boxes inflated by the growth bound, see systems/abcd/between_samples.py) could "
             "meet the avoid set or leave the domain is refused. Steps: logged integration "
             "states of the disturbed closed-loop runs (uniform and vertex disturbances; the "
             "vehicle has w = 0) outside the tube / in an obstacle cell; verification: states "
             "of the fine integrations from the verified samples.")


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
        before = record.get("baseline_rss_mb", float("nan"))
        result.compare(label, f"peak memory MB (ours: whole process, {before:.0f} MB of it "
                       "the interpreter, Drake and numba before the work)",
                       paper["ram_gb"] * 1024, record["peak_rss_mb"])


def _monte_carlo(case: _Case, config: StudyConfig, stream: int, kind: str, controller=None,
                 extra_samples: int = 0, specification: str | None = None,
                 count: int | None = None):
    """Closed-loop runs from x_ref(t0) and random winning cells; w "none", "uniform", "vertex".

    Each run lasts V(x0) + 1 + ``extra_samples`` samples; the judge is the
    controller's own (``specification`` overrides its criterion).
    """

    setup = case.setup
    controller = case.controller if controller is None else controller
    rng = config.rng(100 + stream)
    w = setup.options.disturbance_bound
    disturbance = None if kind == "none" else BoundedDisturbance(w, controller.tau, kind)
    count = MC_RUNS[config.quick] if count is None else count
    cells = controller.cells[controller.value > 0]
    chosen = np.sort(rng.choice(cells, size=min(count - 1, cells.size), replace=False))
    starts = [controller.grid.centers(chosen)]
    if controller.winning_index(setup.initial_state[None, :])[0] >= 0:
        starts.insert(0, setup.initial_state[None, :])
    x0 = np.vstack(starts)
    values = controller.lookup(x0)[2]
    end = (values.astype(float) + 1.0 + extra_samples) * controller.tau
    samples = MonteCarloSamples(x0, np.zeros(len(x0)), end,
                                rng.integers(0, 2**31 - 1, size=len(x0)))
    grid = setup.grid
    domain = np.ones(grid.num_cells, dtype=bool) if setup.domain is None else setup.domain
    judge = AbcdJudge.for_controller(
        controller, CellRegion(grid, domain), CellRegion(grid, setup.target),
        None if setup.avoid is None else CellRegion(grid, setup.avoid))
    if specification is not None:
        judge = AbcdJudge(judge.tau, judge.domain, judge.goal, judge.avoid, specification,
                          judge.inter_sample)
    options = MonteCarloOptions(workers=2, chunk_size=max(1, len(x0) // 4),
                                max_step_size=controller.tau / STEPS_PER_SAMPLE,
                                keep_trajectories=len(x0))
    return run_monte_carlo(AbcdClosedLoopFactory(setup.plant, controller, disturbance), judge,
                           samples, options, config.progress, f"{setup.name} closed loop",
                           executor=config.executor)


def _stay_table(result: StudyResult, directory, config: StudyConfig) -> Table:
    """Reach versus reach-and-stay on the disturbed pendulum, both judged by 'reach and stay'."""

    case = _Case(STAY_CASE, {}, Controller.load(directory / f"{STAY_CASE}_controller.npz"),
                 setup_case(STAY_CASE, config.quick))
    abstraction = Abstraction.load(directory / f"{STAY_CASE}_abstraction.npz")
    least_effort = SynthesisOptions(input_cost=np.sum(abstraction.inputs**2, axis=1))
    stay = Controller.from_synthesis(abstraction, solve_reach_stay(
        abstraction, case.setup.target, options=least_effort))
    stay.save(directory / f"{STAY_CASE}_reach_stay_controller.npz")
    rows = []
    for label, controller in (("reach", case.controller), ("reach_stay", stay)):
        mc = _monte_carlo(case, config, 77, "vertex", controller, STAY_EXTRA_SAMPLES,
                          "reach_stay", STAY_RUNS[config.quick])
        met = mc.metric("sampled_guarantee_met")
        rows.append([label, controller.num_winning, controller.num_goal, mc.num_runs,
                     float(np.nanmean(met)), mc.success_rate,
                     int(np.nansum(mc.metric("samples_left_goal"))),
                     int(np.count_nonzero(mc.metric("samples_left_goal") > 0))])
        if label == "reach_stay":
            result.check(f"{STAY_CASE}: the reach-and-stay controller reaches the goal and "
                         "stays in it at the samples", bool(np.all(met == 1.0)),
                         f"{int(np.count_nonzero(met == 1.0))} of {mc.num_runs}; success "
                         f"(continuous time) {mc.success_rate:.3f}")
    return Table(
        f"Reach versus reach-and-stay ({STAY_CASE}, vertex disturbances, runs of V(x0) + "
        f"{STAY_EXTRA_SAMPLES + 1} samples, both judged by 'reach, then stay')",
        ["controller", "winning cells", "goal cells (value 0)", "runs",
         "reach and stay at the samples (sampled guarantee met)",
         "success (continuous time)", "samples outside the goal after reaching it",
         "runs that left the goal"], rows,
        note="A reach controller holds its goal input once in the goal and promises nothing "
             "after; reach-and-stay (solve_reach_stay) keeps the largest invariant part of the "
             "goal with a safety controller and reaches it. The reach controller is judged "
             "here by the stronger criterion only to show the difference.")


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
