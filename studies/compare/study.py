"""Which controller, when? The two-stage LQR, MPC, LQG and ABCD on the same tube, under the same w.

For the paper's disturbed pendulum and unicycle tube cases (``studies.bench.abcd``),
the cart-pole of ``cart_pole.sdf`` in the beyond study's 4-D tube over the end
of its swing-up (``cart_pole_w``: the same reference, tube, inputs and |w|;
its reference is solved once here and handed to every design process) and,
in the full run, the pendulum tube rebuilt at the node spacing the synthesis
diagnostics propose (``pendulum_w_connected``), every controller of
``studies.compare.cases`` -- the saturated two-stage LQR tracker (the case's
own weights, Bryson's rule) and the abstraction controller (sampled guarantee,
guarantee between samples) -- runs from the same initial states under the
same disturbance classes: none, uniform, vertex (bang-bang), and a worst case
searched for each controller (``diagrams.worst_case``). One judge
(``studies.compare.judge``) scores every run: in the tube at every sample and
at every integration step, the goal reached, tracking error and effort.
Each ABCD design runs in a fresh process for its time and peak memory
(``studies.compare.designs``), each LQR design (Riccati solves) in the study's process
with the resident memory it adds; each controller's guarantee is stated: ABCD's
winning set, certified ball and ``verify_controller`` result, the LQR's
sampled region of attraction; each abstraction gets its synthesis diagnostics. Then
certificates beside certificates (``studies.compare.certificates``): per case a table and a
figure of each controller's certified set in one norm -- the LQR's sums-of-squares stage-1
region and funnel over the window (w = 0), ABCD's winning set (|w| <= W) -- beside the
sampled estimate, each absent set with the reason.

On the pendulum and cart-pole cases two more: the MPC tracker of
``studies.compare.mpc`` (from the first few initial states: a QP every sample) runs
every class and the worst-case search like the others; and the noisy loops of
``studies.compare.output_feedback`` (the tracker on the exact state, on the raw partial
measurements, LQG) run from the same initial states under the same noise seeds, with a
table, an estimation-error figure against the predicted 3-sigma band and its check.

Checks: every ABCD run from a winning initial state, under every class and
the worst case found, meets its guarantee (the goal, in the tube at every
sample; also between samples for the ``inter_sample`` variants); verify_controller
finds no violation; the diagnostics call a tube connected exactly when the densely
sampled reference stays inside it; a variant built on the input grid another's
diagnostics propose (``abcd_inter_fine``) uses the proposed step and wins every
cell the other wins (its inputs contain the other's).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence

import numpy as np

from diagrams.animation import animate_runs, scene_for_plant
from diagrams.worst_case import WorstCaseOptions
from studies.compare.cases import (
    CASE_NAMES,
    SOLVED_REFERENCE_CASES,
    comparison_case,
)
from studies.compare.certificates import (
    abcd_row,
    certificates_figure,
    certificates_table,
    lqr_sets,
    mpc_row,
    timed,
)
from studies.compare.designs import lqr_record, run_design_in_subprocess
from studies.compare.figures import runs_figure
from studies.compare.mpc import (
    MPC,
    MPC_CASES,
    MPC_RUNS,
    MPC_WORST_EVALUATIONS,
    design_case_mpc,
    mpc_guarantee,
)
from studies.compare.output_feedback import (
    NOISY_CASES,
    design_case_lqg,
    estimation_figure,
    inside_band,
    noisy_rows,
    noisy_table,
    run_noisy,
)
from studies.compare.runs import (
    CLASSES,
    RunSizes,
    compute_per_sample_ms,
    horizon,
    initial_states,
    lqr_region_of_attraction,
    run_class,
    search_worst,
    winning_ball_radius,
    winning_values,
)
from studies.compare.tables import (
    design_row,
    design_table,
    diagnostics_row,
    diagnostics_table,
    run_row,
    runs_table,
    worst_row,
    worst_table,
)
from studies.harness.animations import record_safely
from studies.harness.cli import study_main
from studies.harness.config import StudyConfig
from studies.harness.results import StudyResult
from systems.abcd import Controller
from systems.executors import InProcessExecutor
from systems.lqr import TwoStageTracker

NAME = "compare"
TITLE = ("Which controller, when? Two-stage LQR, LQG, MPC and ABCD under the same "
         "disturbances")

SIZES = {
    True: RunSizes(runs=8, worst_starts=1, roa_samples=8, roa_steps=3,
                   worst=WorstCaseOptions(segments=4, refinements=1, random_starts=2,
                                          max_evaluations=24)),
    False: RunSizes(runs=20, worst_starts=1, roa_samples=20, roa_steps=3,
                    worst=WorstCaseOptions(segments=8, refinements=2, random_starts=2,
                                           max_evaluations=30)),
}
"""Per case (quick, full): initial states, worst-case starts and search, ROA sampling. The full
sizes are the main job's: every check runs on every class and controller, with fewer draws."""

CASE_RUNS = {"cart_pole_w": {True: 8, False: 60}}
"""Initial states where a case needs other than ``SIZES``: the cart-pole's abcd wins about one
in eight states of its first node box, so its 'where abcd wins x0' column needs more draws."""

FIGURE_RUNS = 12
"""Runs per controller drawn in the figures."""

NOISY_RUNS = {True: 8, False: 12}
"""Initial states (the first of the case's) of the three noisy loops (quick, full)."""

BAND_FRACTION = 0.95
"""The LQG's estimation error must lie inside its predicted 3-sigma band (99.7 % for a
consistent Gaussian error) at this fraction of the points at least."""


def run(config: StudyConfig) -> StudyResult:
    result = StudyResult(NAME, TITLE)
    result.summary = (
        "Which controller, when: the saturated two-stage LQR tracker, the MPC tracker (input "
        "box hard, tube soft) and the abstraction controllers on the same tubes (disturbed "
        "pendulum, unicycle, cart-pole of cart_pole.sdf), from the same initial states under "
        "the same disturbance classes (none, uniform, vertex, a searched worst case); and, on "
        "partial noisy measurements, the LQR on the exact state, on the raw measurements and "
        "LQG, under the same noise seeds. One judge scores every run: in the tube at every "
        "sample and integration step, goal reached, tracking error, effort and compute per "
        "sample; beside each design's cost and the guarantee it claims.")
    directory = config.study_dir(NAME)
    sizes = SIZES[config.quick]
    tables = {"runs": [], "worst": [], "designs": [], "diagnostics": [], "noisy": [],
              "certificates": []}
    names = CASE_NAMES[config.quick]
    for i, name in enumerate(names):
        runs = CASE_RUNS.get(name, {}).get(config.quick, sizes.runs)
        _run_case(name, config, dataclasses.replace(sizes, runs=runs), directory, result, tables,
                  stream=100 * (i + 1))
        config.report("compare cases", i + 1, len(names))
    result.tables += [*runs_table(tables["runs"], config.quick),
                      *worst_table(tables["worst"], sizes.worst), design_table(tables["designs"]),
                      *tables["certificates"],
                      *diagnostics_table(tables["diagnostics"]),
                      noisy_table(tables["noisy"], config.quick)]
    return result


def _run_case(name: str, config: StudyConfig, sizes: RunSizes, directory, result: StudyResult,
              tables: dict, stream: int) -> None:
    case = comparison_case(name, config.quick)
    reference_path = _shared_reference(case, directory / "designs", result)
    records, controllers = {}, {}
    for controller in case.controllers:
        records[controller], controllers[controller] = designed(
            case, controller, config, directory / "designs", reference_path)
    if case.name in MPC_CASES:
        lqr_name = case.lqr_variants[0].name
        records[MPC], controllers[MPC] = design_case_mpc(case, controllers[lqr_name], lqr_name)
        result.notes.append(
            f"{case.name} mpc: {records[MPC]['note']}; it runs from the first "
            f"{MPC_RUNS[config.quick]} initial states, its worst-case search stops after "
            f"{MPC_WORST_EVALUATIONS[config.quick]} simulations (a QP every sample).")
    states = initial_states(case, sizes.runs, config.rng(stream))
    values = winning_values(controllers, states)
    end = horizon(case, {k: v[v >= 0] for k, v in values.items()})
    abcd_wins = values["abcd"] >= 0
    panels, sampled = {}, {}
    for c, (controller_name, controller) in enumerate(controllers.items()):
        kept = None
        count = MPC_RUNS[config.quick] if controller_name == MPC else states.shape[0]
        executor = InProcessExecutor() if controller_name == MPC else None
        for kind in CLASSES:
            mc = run_class(case, controller, kind, states[:count], end, config.rng(
                stream + 1 + kind_index(kind)), FIGURE_RUNS if kind == "vertex" else 0,
                config.progress, executor)
            tables["runs"].append(run_row(name, controller_name, kind, mc, abcd_wins[:count],
                                          compute_per_sample_ms(case, mc, end)))
            _check_abcd(result, case, controller_name, kind, mc, values)
            kept = mc if kind == "vertex" else kept
        searched = sizes if controller_name != MPC else dataclasses.replace(
            sizes, worst=dataclasses.replace(
                sizes.worst, max_evaluations=MPC_WORST_EVALUATIONS[config.quick]))
        worst = _worst_cases(case, controller_name, controller, states, end, searched,
                             config.rng(stream + 10 + c), values, tables, result)
        panels[controller_name] = (kept, worst)
        tables["designs"].append(_design(case, controller_name, controller, records, end, sizes,
                                         config.rng(stream + 20 + c), kept, sampled))
        if case.abcd_variant(controller_name):
            tables["diagnostics"].append(diagnostics_row(name, controller_name,
                                                         records[controller_name]))
            _check_design(result, name, controller_name, records[controller_name])
    _check_follows(result, case, records, controllers)
    _certificates(case, controllers, records, sampled, config, directory, result, tables)
    result.figures.append(runs_figure(case, panels, directory))
    if name in NOISY_CASES:
        _noisy(case, states[:NOISY_RUNS[config.quick]], end, config, directory, result, tables,
               stream + 30)
    runs = [(label, kept.trajectories[0]) for label, (kept, _) in panels.items()
            if kept is not None and kept.trajectories]
    record_safely(result, lambda: animate_runs(
        scene_for_plant(case.setup.plant, tube=case.setup.tube), [run for _, run in runs],
        directory / f"animation_{name}.html",
        f"{name}: the same first initial state under vertex w, one run per controller",
        [label for label, _ in runs]))
    (directory / f"{name}_designs.json").write_text(json.dumps(records, indent=2))


def _noisy(case, states, end, config: StudyConfig, directory, result: StudyResult, tables: dict,
           stream: int) -> None:
    """The three noisy loops of ``studies.compare.output_feedback``: rows, figure, checks."""
    lqg = design_case_lqg(case)
    runs = run_noisy(case, lqg, states, end, config.rng(stream), states.shape[0],
                     config.progress, InProcessExecutor())
    kalman = runs["lqg"]
    tables["noisy"] += noisy_rows(case, runs, end)
    result.figures.append(estimation_figure(case, lqg, kalman, end, directory))
    inside = inside_band(case, lqg, kalman, end)
    result.check(f"{case.name} lqg: the estimation error stays inside its predicted 3-sigma "
                 f"band (at >= {BAND_FRACTION:.0%} of the run x state x time points)",
                 inside >= BAND_FRACTION, f"{inside:.1%} inside")
    result.check(f"{case.name}: every noisy loop finished (lqr, lqr_raw, lqg)",
                 all(mc.num_errors == 0 for mc in runs.values()),
                 ", ".join(f"{k}: {mc.num_errors} errors" for k, mc in runs.items()))


def designed(case, controller: str, config: StudyConfig, directory, reference_path):
    """(record, loaded controller) of one design: an ABCD variant in a fresh process (its peak
    memory alone), an LQR variant in this process (``lqr_record``: the memory it adds)."""
    if case.abcd_variant(controller):
        record, path = run_design_in_subprocess(case.name, controller, config.quick, directory,
                                                config.seed, reference_path)
        return record, Controller.load(path)
    directory.mkdir(parents=True, exist_ok=True)
    record = lqr_record(case, controller, directory / f"{case.name}_{controller}.npz",
                        fresh_process=False)
    return record, TwoStageTracker.load(directory / f"{case.name}_{controller}.npz")


def _shared_reference(case, directory, result: StudyResult):
    """A solved reference, saved for the design processes (None: the case builds its own)."""
    if case.name not in SOLVED_REFERENCE_CASES:
        return None
    directory.mkdir(parents=True, exist_ok=True)
    reference = case.setup.reference
    result.notes.append(
        f"{case.name}: reference {reference.method} ({reference.quality}, t_f = "
        f"{reference.t_f:g} s, replay |x(t_f) - x_g| = {reference.replay_final_error:.2g}), "
        "solved once and given to every design process; " + case.setup.note)
    return reference.save(directory / f"{case.name}_reference.npz")


def kind_index(kind: str) -> int:
    return CLASSES.index(kind)


def _worst_cases(case, controller_name, controller, states, end, sizes, rng, values, tables,
                 result) -> list:
    judge = case.judge()
    records = []
    for index in range(min(sizes.worst_starts, states.shape[0])):
        worst = search_worst(case, controller, states[index], end, rng, sizes.worst)
        metrics = judge.measure(worst.record)
        wins = bool(values["abcd"][index] >= 0)
        tables["worst"].append(worst_row(case.name, controller_name, index, wins, worst,
                                         metrics))
        records.append(worst.record)
        variant = case.abcd_variant(controller_name)
        if variant and values[controller_name][index] >= 0:
            ok = metrics["reached_goal"] > 0 and metrics["in_tube_samples"] > 0
            if variant.inter_sample:
                ok = ok and metrics["in_tube_dense"] > 0
            result.check(f"{case.name} {controller_name}: the worst w found from initial state "
                         f"{index} does not break its guarantee", ok,
                         f"badness {worst.objective:.3g} after {worst.evaluations} runs")
    return records


def _check_abcd(result, case, controller_name, kind, mc, values) -> None:
    """ABCD's own guarantee on its winning initial states (dense with inter_sample only)."""
    variant = case.abcd_variant(controller_name)
    if variant is None:
        return
    wins = values[controller_name] >= 0
    reached = mc.metric("reached_goal") > 0
    sampled = mc.metric("in_tube_samples") > 0
    ok = reached & sampled
    if variant.inter_sample:
        ok &= mc.metric("in_tube_dense") > 0
    ok &= mc.verdicts != "error"
    detail = (f"{int(np.count_nonzero(ok[wins]))} of {int(np.count_nonzero(wins))}" if wins.any()
              else "no initial state wins: nothing is promised (see the synthesis diagnostics)")
    result.check(f"{case.name} {controller_name} (w: {kind}): every run from a winning initial "
                 "state meets the guarantee", bool(np.all(ok[wins])), detail)


def _certificates(case, controllers, records, sampled, config: StudyConfig, directory,
                  result: StudyResult, tables: dict) -> None:
    """Each controller's certified set in one norm (``studies.compare.certificates``)."""
    rows, found = [], {}
    for name, controller in controllers.items():
        if name == MPC:
            rows.append(mpc_row(case, name))
        elif case.abcd_variant(name):
            rows.append(abcd_row(case, name, controller, records[name]))
        else:
            found[name] = lqr_sets(case, name, controller, sampled[name], config.quick)
            rows += found[name].rows
            goal = found[name].goal
            if goal is not None:
                result.check(f"{case.name} {name}: its stage-1 region is certified by sums of "
                             "squares (w = 0)", goal.certified,
                             f"rho = {goal.rho:.4g}, {goal.status}")
    tables["certificates"].append(certificates_table(case.name, rows))
    result.figures.append(certificates_figure(case, found, controllers, sampled, directory))


def _design(case, controller_name, controller, records, end, sizes, rng, vertex_runs,
            sampled: dict) -> list:
    record = records[controller_name]
    center = case.tube.node_states[0]
    if controller_name == MPC:
        return design_row(case.name, controller_name, record, mpc_guarantee(vertex_runs),
                          float("nan"), "none")
    if case.abcd_variant(controller_name):
        radius = winning_ball_radius(controller, center)
        initial = (f"V(x_ref(t0)) = {record['initial_value']}" if record["initial_wins"]
                   else "x_ref(t0) loses")
        guarantee = (f"winning {record['winning']} of {record['cells']} tube cells; {initial}; "
                     f"verify_controller: {record['verification']['summary']}")
        return design_row(case.name, controller_name, record, guarantee, radius, "certified")
    roa, seconds = timed(lambda: lqr_region_of_attraction(case, controller, end, rng, sizes))
    sampled[controller_name] = (float(roa.radii[0]), seconds)
    rejected = float(roa.rejected[0])
    guarantee = (f"every one of {sizes.roa_samples} vertex-disturbed runs succeeds at radius "
                 f"{roa.radii[0]:.3g}" + ("" if np.isinf(rejected) else
                                          f", some fail at {rejected:.3g}")
                 + f" ({roa.runs} runs)")
    return design_row(case.name, controller_name, record, guarantee, float(roa.radii[0]),
                      "sampled estimate")


def _check_follows(result, case, records, controllers) -> None:
    """A variant on the input grid another's diagnostics propose: that grid, and no cell lost."""
    for variant in case.abcd_variants:
        if not variant.follows:
            continue
        diagnostics = records[variant.follows]["diagnostics"]
        proposed = diagnostics["binding_proposed"]
        result.check(f"{case.name} {variant.name}: its input step is the one {variant.follows}'s "
                     "diagnostics propose", diagnostics["binding"] == "inputs" and proposed is
                     not None and np.allclose(proposed, variant.input_step),
                     f"binding {diagnostics['binding']}, proposed {proposed}, used "
                     f"{list(variant.input_step)}")
        coarse, fine = controllers[variant.follows], controllers[variant.name]
        kept = np.isin(coarse.cells, fine.cells)
        result.check(f"{case.name} {variant.name}: wins every cell {variant.follows} wins (its "
                     f"inputs hold {variant.follows}'s)", bool(np.all(kept)),
                     f"{fine.num_winning} cells win against {coarse.num_winning}; "
                     f"{int(np.count_nonzero(~kept))} of {variant.follows}'s lost")


def _check_design(result, case_name, controller_name, record) -> None:
    verification = record["verification"]
    result.check(f"{case_name} {controller_name}: verify_controller finds no violation",
                 verification["violations"] == 0, verification["summary"])
    d = record["diagnostics"]
    outside = d["reference_outside"]
    result.check(f"{case_name} {controller_name}: the diagnostics call the tube connected "
                 "exactly when the dense reference stays in it",
                 d["tube_connected"] == (outside == 0.0),
                 f"connected: {d['tube_connected']}, reference outside: {outside:.2%}")
    for line in d["messages"]:
        if not d["tube_connected"] or d["binding"]:
            result.notes.append(f"{case_name} {controller_name} diagnostics: {line}")


def main(argv: Sequence[str] | None = None) -> int:
    return study_main(NAME, TITLE, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
