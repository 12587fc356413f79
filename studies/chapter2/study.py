"""Chapter 2: references for the paper's three problems by every method, and a mesh study.

Problems (section 2.3): pendulum (0, 0) -> (pi, 0), pendulum (-0.5, 3) -> (pi, 0),
3-state system (-pi, -pi, -pi) -> (0, 0, 0), |u| <= 5 (the paper bounds u only
for the pendulum; the same bound is used for the 3-state system). Objective:
integral of u^2 + w t_f with free t_f (w = systems.trajopt.catalog.TIME_WEIGHT), and
min-effort with t_f fixed to the paper's values (the paper does not state its
objective). Methods at N = 20: Hermite-Simpson collocation (Drake), orthogonal
Legendre-Gauss and Radau collocation with D = 3, multiple shooting (RK4, 4
substeps), single shooting. Every reference is replayed open-loop.

Every method starts from the straight-line guess ("cold"). These problems
have several local optima, so cold starts may land in different ones; the
cost agreement check therefore also solves every method warm-started from the
collocation reference, i.e. in the same basin. A multi-start table reports the
best optimum found from several seeded guesses and the spread of the optima
(free t_f), and a mesh-refinement table the N at which the replay error meets a
tolerance. Every reference carries a quality verdict: the study fails on
"failed" and warns (a note and a logged warning) on "acceptable".
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from studies.harness.cli import study_main
from studies.harness.config import StudyConfig
from studies.harness.results import StudyResult, Table, split_table
from systems.errors import SolverFailedError  # noqa: E402
from systems.trajopt import (  # noqa: E402
    START_COLUMNS,
    CollocationOptions,
    MultipleShootingOptions,
    MultiStartOptions,
    OrthogonalCollocationOptions,
    Reference,
    RefinementOptions,
    SingleShootingOptions,
    TrajectoryProblem,
    refine_mesh,
    replay,
    solve_multistart,
    solve_trajectory,
    straight_line,
)
from systems.trajopt.catalog import (  # noqa: E402
    PAPER_CPU_SECONDS,
    PAPER_FINAL_TIME,
    PROBLEMS,
    TIME_WEIGHT,
    make_problem,
)

_log = logging.getLogger(__name__)

NAME = "chapter2"
TITLE = "Chapter 2: trajectory optimization by collocation, orthogonal collocation and shooting"

METHODS = {
    "collocation": CollocationOptions(),
    "legendre_D3": OrthogonalCollocationOptions(degree=3, points="legendre"),
    "radau_D3": OrthogonalCollocationOptions(degree=3, points="radau"),
    "multiple_shooting": MultipleShootingOptions(),
    "single_shooting": SingleShootingOptions(),
}

REPLAY_BOUND = {
    "collocation": 0.2, "legendre_D3": 1e-3, "radau_D3": 5e-2,
    "multiple_shooting": 1e-2, "single_shooting": 1e-2,
}
"""|x(t_f) - goal| of the open-loop replay at N = 20 (unstable plants amplify defects)."""

GOAL_TOLERANCE = 1e-6
AGREEMENT_TOLERANCE = 0.03
"""Relative cost spread of warm-started methods at N = 20 (first- vs zero-order hold)."""

MESH_SEGMENTS = (10, 20, 40, 80)
MESH_DEGREES = (1, 2, 3, 4, 5)

MULTISTART = MultiStartOptions(starts=8, seed=0)
QUICK_MULTISTART = MultiStartOptions(starts=3, seed=0)

REFINEMENT = {"pendulum_swing_up": RefinementOptions(tolerance=1e-4),
              "cartpole_swing_up": RefinementOptions(tolerance=1e-3)}
"""Replay-error targets of the mesh-refinement table (collocation, t_f fixed)."""
QUICK_REFINEMENT = {"pendulum_swing_up": RefinementOptions(tolerance=1e-3)}


def _paper_method(label: str) -> str:
    return "multiple_shooting" if "shooting" in label else "collocation"


def _solve(problem: TrajectoryProblem, label: str, guess: Reference | None):
    try:
        return solve_trajectory(problem, METHODS[label], guess), ""
    except SolverFailedError as error:
        return None, error.status


def _row(problem_name, objective, label, guess_name, reference, failure, N):
    degree = METHODS[label].degree if hasattr(METHODS[label], "degree") else "-"
    paper_s = PAPER_CPU_SECONDS[problem_name][_paper_method(label)]
    if reference is None:
        return [problem_name, objective, label, guess_name, N, degree, False, failure,
                "failed"] + [float("nan")] * 8 + [paper_s, float("nan")]
    ours = reference.build_s + reference.solve_s
    return [problem_name, objective, label, guess_name, N, degree, True, reference.status,
            reference.quality, reference.t_f, reference.cost, reference.iterations,
            reference.build_s, reference.solve_s, reference.replay_final_error,
            reference.replay_max_deviation, PAPER_FINAL_TIME[problem_name], paper_s,
            paper_s / ours]


COLUMNS = ["problem", "objective", "method", "guess", "N", "D", "success", "status", "quality",
           "t_f [s]", "cost", "iterations", "build [s]", "solve [s]", "replay final error",
           "replay max deviation", "paper t_f [s]", "paper CPU [s]", "paper/ours"]
SIGNIFICANT = {"paper t_f [s]": 5}
"""The paper prints t_f with 4 decimals (1.9514 s)."""
REFERENCE_PARTS = [
    ("the solve", ["guess", "N", "D", "success", "status", "quality", "iterations"]),
    ("the reference beside the paper's", ["t_f [s]", "cost", "replay final error",
                                          "replay max deviation", "paper t_f [s]"]),
    ("time beside the paper's", ["build [s]", "solve [s]", "paper CPU [s]", "paper/ours"]),
]
"""The references table's columns after problem, objective and method, as three tables."""
MULTISTART_COLUMNS = ["problem", "starts", "usable", "best cost", "best t_f [s]", "best start",
                      "best guess", "straight-line cost", "straight-line t_f [s]", "min cost",
                      "max cost", "spread"]
MULTISTART_PARTS = [
    ("the best start", ["starts", "usable", "best cost", "best t_f [s]", "best start",
                        "best guess"]),
    ("beside the straight line, and the spread",
     ["straight-line cost", "straight-line t_f [s]", "min cost", "max cost", "spread"]),
]


SINGLE_SHOOTING_SKIPPED = ("nonlinear3d_transfer",)
"""Single shooting fails on the 3-state system (SNOPT: infeasible, from the straight line and
warm-started from collocation): its knots are the RK4 flow through all 20 segments of an
11 s horizon, too sensitive to the early inputs. The paper ran no single shooting at all."""


def _methods(config: StudyConfig, name: str, fixed: bool) -> Sequence[str]:
    """Quick mode drops radau and the slow single shooting except on the fixed-t_f swing-up."""
    labels = list(METHODS)
    if name in SINGLE_SHOOTING_SKIPPED:
        labels.remove("single_shooting")
    if config.quick:
        keep_single = fixed and name == "pendulum_swing_up"
        labels = [label for label in labels if label != "radau_D3" or fixed]
        labels = [label for label in labels if label != "single_shooting" or keep_single]
    return labels


def _solve_all(config: StudyConfig, result: StudyResult, directory):
    """Cold solves of every problem by every method; returns rows and references."""
    rows, references = [], {}
    cases = [(name, fixed) for name in PROBLEMS for fixed in (False, True)]
    for i, (name, fixed) in enumerate(cases):
        config.report("chapter 2 references", i, len(cases))
        problem = make_problem(name, fixed_time=fixed)
        objective = "min-effort, t_f fixed" if fixed else f"u^2 + {TIME_WEIGHT} t_f"
        for label in _methods(config, name, fixed):
            reference, failure = _solve(problem, label, straight_line(problem))
            rows.append(_row(name, objective, label, "straight line", reference, failure, 20))
            if reference is None:  # say so, then warm-start from the collocation reference
                result.notes.append(f"{label} failed from the straight line on {problem.name}: "
                                    f"{failure}; re-solved warm-started from collocation")
                reference, failure = _solve(problem, label, references[(name, fixed,
                                                                        "collocation")])
                rows.append(_row(name, objective, label, "warm (collocation)", reference,
                                 failure, 20))
            result.check(f"{problem.name} {label}: solved", reference is not None, failure)
            if reference is None:
                continue
            references[(name, fixed, label)] = reference
            reference.save(directory / "references" / f"{problem.name}_{label}.npz")
            _check_reference(result, problem, label, reference)
    config.report("chapter 2 references", len(cases), len(cases))
    return rows, references


def check_quality(result: StudyResult, what: str, reference: Reference) -> None:
    """Fail the study on a "failed" reference; warn (note and log) on an "acceptable" one."""
    result.check(f"{what}: quality not failed", reference.quality != "failed",
                 f"{reference.quality}: {reference.quality_detail}")
    if reference.quality == "acceptable":
        _log.warning("%s is only acceptable: %s", what, reference.quality_detail)
        result.notes.append(f"warning: {what} is only acceptable: {reference.quality_detail}")


def _check_reference(result: StudyResult, problem, label: str, reference: Reference) -> None:
    check_quality(result, f"{problem.name} {label}", reference)
    final_gap = float(np.max(np.abs(reference.x_final - problem.goal_state)))
    result.check(f"{problem.name} {label}: reaches the goal", final_gap < GOAL_TOLERANCE and
                 reference.replay_final_error < REPLAY_BOUND[label],
                 f"NLP |x_N - goal|_inf = {final_gap:.1e}; replay |x(t_f) - goal| = "
                 f"{reference.replay_final_error:.2e} (bound {REPLAY_BOUND[label]:.0e})")


def _agreement(config: StudyConfig, result: StudyResult, references) -> Table:
    """Every method warm-started from the collocation reference: same basin, same cost?"""
    rows = []
    for name in PROBLEMS:
        for fixed in (False, True):
            problem = make_problem(name, fixed_time=fixed)
            seed = references[(name, fixed, "collocation")]
            costs = {}
            for label in _methods(config, name, fixed):
                reference, failure = _solve(problem, label, seed)
                costs[label] = reference.cost if reference is not None else float("nan")
                rows.append([problem.name, label, costs[label],
                             reference.t_f if reference is not None else float("nan")])
            values = np.array(list(costs.values()))
            spread = float((values.max() - values.min()) / values.min())
            result.check(f"{problem.name}: methods agree on the cost",
                         bool(np.all(np.isfinite(values))) and spread < AGREEMENT_TOLERANCE,
                         f"relative spread {spread:.2e} (tolerance {AGREEMENT_TOLERANCE})")
    return Table("Cost of each method warm-started from the collocation reference (N = 20)",
                 ["problem", "method", "cost", "t_f [s]"], rows,
                 note="Same local optimum for all methods; the remaining spread is the "
                      "discretization (first-order-hold vs held input).")


def _mesh_methods(config: StudyConfig) -> dict:
    if config.quick:
        return {"collocation": CollocationOptions(),
                "legendre_D3": OrthogonalCollocationOptions(degree=3),
                "multiple_shooting": MultipleShootingOptions()}
    methods = {"collocation": CollocationOptions()}
    for degree in MESH_DEGREES:
        methods[f"legendre_D{degree}"] = OrthogonalCollocationOptions(degree=degree)
    methods["radau_D3"] = OrthogonalCollocationOptions(degree=3, points="radau")
    methods["multiple_shooting"] = MultipleShootingOptions()
    return methods


def _mesh_study(config: StudyConfig, result: StudyResult, seed: Reference):
    """Free-t_f swing-up against N and D, warm-started from the N = 20 collocation reference."""
    segments = (10, 20) if config.quick else MESH_SEGMENTS
    methods = _mesh_methods(config)
    rows, series = [], {}
    total, done = len(methods) * len(segments), 0
    for label, options in methods.items():
        for N in segments:
            config.report("chapter 2 mesh study", done, total)
            done += 1
            problem = make_problem("pendulum_swing_up", num_segments=N)
            r = solve_trajectory(problem, options, seed)
            series.setdefault(label, []).append((N, r.cost, r.t_f, r.replay_final_error))
            degree = getattr(options, "degree", "-")
            rows.append([label, N, degree, r.quality, r.t_f, r.cost, r.iterations, r.solve_s,
                         r.replay_final_error, r.replay_max_deviation])
    config.report("chapter 2 mesh study", total, total)
    for label, values in series.items():
        errors = [v[3] for v in values]
        result.check(f"mesh study {label}: replay error falls from N = {segments[0]} to "
                     f"{segments[-1]}", errors[-1] < errors[0],
                     f"{errors[0]:.2e} -> {errors[-1]:.2e}")
        if len(values) >= 3:
            changes = np.abs(np.diff([v[1] for v in values]))
            result.check(f"mesh study {label}: cost converges", changes[-1] < changes[0],
                         f"|cost change| {changes[0]:.2e} -> {changes[-1]:.2e}")
    table = Table("Mesh study: free-t_f pendulum swing-up against N and D",
                  ["method", "N", "D", "quality", "t_f [s]", "cost", "iterations", "solve [s]",
                   "replay final error", "replay max deviation"], rows,
                  note="All warm-started from the N = 20 collocation reference (one local "
                       "optimum). D is the orthogonal collocation degree. The held-input "
                       "methods (orthogonal collocation, shooting) share one cost sequence: "
                       "their cost error is that of a piecewise-constant u, O(1/N^2), whatever "
                       "D; D sets how exactly the dynamics are met (the replay error).")
    return table, series


def _multistart(config: StudyConfig, result: StudyResult) -> list[Table]:
    """Best optimum and spread over seeded starts on the paper's free-t_f problems."""
    multistart = QUICK_MULTISTART if config.quick else MULTISTART
    names = ("pendulum_swing_up",) if config.quick else tuple(PROBLEMS)
    summary, starts = [], []
    for i, name in enumerate(names):
        config.report("chapter 2 multi-start", i, len(names))
        problem = make_problem(name)
        outcome = solve_multistart(problem, CollocationOptions(), multistart)
        first = outcome.starts[0]
        best = outcome.best
        check_quality(result, f"{problem.name} multi-start best", best)
        result.check(f"{problem.name}: multi-start no worse than the straight-line start",
                     not first.usable or best.cost <= first.cost + 1e-9,
                     f"best {best.cost:.6g} (start {outcome.best_index}), straight line "
                     f"{first.cost:.6g}")
        summary.append([problem.name, multistart.starts, int(outcome.costs.size), best.cost,
                        best.t_f, outcome.best_index, outcome.starts[outcome.best_index].kind,
                        first.cost, first.t_f, float(outcome.costs.min()),
                        float(outcome.costs.max()), outcome.spread])
        starts.extend([problem.name] + row for row in outcome.rows())
    config.report("chapter 2 multi-start", len(names), len(names))
    return [
        *split_table(
              "Multi-start: the best local optimum of the free-t_f problems (collocation)",
              MULTISTART_COLUMNS, summary, ["problem"], MULTISTART_PARTS,
              note=f"Starts: the straight line, then seeded rollouts, perturbed guesses and "
                   f"t_f spreads (seed {multistart.seed}); usable = quality solved or "
                   "acceptable. The chapter 3-4 references are the best start of "
                   "systems.trajopt.catalog.paper_reference."),
        Table("Multi-start: every start", ["problem"] + START_COLUMNS, starts),
    ]


def _refinement(config: StudyConfig, result: StudyResult) -> Table:
    """Mesh refinement (collocation, t_f fixed) until the replay error meets a tolerance."""
    targets = QUICK_REFINEMENT if config.quick else REFINEMENT
    rows = []
    for name, refinement in targets.items():
        problem = make_problem(name, fixed_time=True)
        outcome = refine_mesh(problem, CollocationOptions(), refinement)
        result.check(f"{problem.name}: mesh refinement reaches replay error "
                     f"{refinement.tolerance:g}", outcome.reached,
                     f"N = {outcome.num_segments}, replay "
                     f"{outcome.reference.replay_final_error:.2e}")
        for step in outcome.steps:
            rows.append([problem.name, refinement.tolerance, step.num_segments,
                         step.replay_error, step.cost, step.quality, step.iterations,
                         step.solve_s])
    return Table("Mesh refinement: N doubled, warm-started, until the replay error meets the "
                 "tolerance", ["problem", "tolerance", "N", "replay error", "cost", "quality",
                               "iterations", "solve [s]"], rows)


def _plot_problem(path, name: str, references: dict, plant) -> None:
    labels = [label for label in METHODS if label in references]
    three_d = plant.n == 3
    fig = plt.figure(figsize=(13, 3.0 * len(labels)))
    for row, label in enumerate(labels):
        ref = references[label]
        sim = replay(ref, plant)
        ax = fig.add_subplot(len(labels), 3, 3 * row + 1)
        t = np.linspace(ref.t0, ref.t_f, 400)
        x = ref.x(t)
        for i in range(plant.n):
            ax.plot(t, x[i], label=f"{plant.state_names[i]} (x_ref)")
            ax.plot(sim.times, sim.simulated_states[i], "k--", lw=0.8)
        ax.set(xlabel="t [s]", ylabel="state", title=f"{label}: states (-- open-loop replay)")
        ax.legend(fontsize=7)
        ax = fig.add_subplot(len(labels), 3, 3 * row + 2,
                             projection="3d" if three_d else None)
        ax.plot(*x, lw=1.5)
        ax.scatter(*ref.states[:, [0, -1]], c=["g", "r"])
        ax.set(xlabel=plant.state_names[0], ylabel=plant.state_names[1],
               title=f"{label}: phase portrait")
        if three_d:
            ax.set_zlabel(plant.state_names[2])
        ax = fig.add_subplot(len(labels), 3, 3 * row + 3)
        ax.plot(t, ref.u(t)[0])
        ax.set(xlabel="t [s]", ylabel=plant.input_names[0], title=f"{label}: control")
    fig.suptitle(f"{name}: reference by each method (N = 20)")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def _plot_mesh(path, series: dict) -> None:
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    for label, values in series.items():
        N, cost, t_f, err = (np.array(v) for v in zip(*values, strict=True))
        axes[0].plot(N, cost, "o-", label=label)
        axes[1].plot(N, t_f, "o-", label=label)
        axes[2].semilogy(N, err, "o-", label=label)
    for ax, what in zip(axes, ("cost", "t_f [s]", "replay |x(t_f) - goal|"), strict=True):
        ax.set(xlabel="N (segments)", ylabel=what)
        ax.set_xscale("log", base=2)
    axes[2].legend(fontsize=7)
    fig.suptitle("Mesh study: free-t_f pendulum swing-up")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def _headline(result: StudyResult, references: dict) -> None:
    """Tables 2.2-2.4 in the README: CPU time at the paper's t_f, and the free-t_f optimum."""
    for name in PROBLEMS:
        label = f"{name} (Table 2.{2 + list(PROBLEMS).index(name)})"
        for method, paper_method in (("collocation", "collocation"),
                                     ("multiple_shooting", "multiple_shooting")):
            reference = references.get((name, True, method))
            if reference is not None:
                result.compare(label, f"{method} CPU s (build + solve, t_f fixed)",
                               PAPER_CPU_SECONDS[name][paper_method],
                               reference.build_s + reference.solve_s)
        free = references.get((name, False, "collocation"))
        if free is not None:
            result.compare(label, f"t_f s (ours: free, u^2 + {TIME_WEIGHT} t_f)",
                           PAPER_FINAL_TIME[name], free.t_f)


def run(config: StudyConfig) -> StudyResult:
    result = StudyResult(NAME, TITLE)
    result.summary = (
        "Open-loop references for the paper's three problems (pendulum swing-up, pendulum "
        "moving start, 3-state transfer, |u| <= 5) by every transcription: Hermite-Simpson, "
        "Legendre and Radau collocation, multiple and single shooting, free and fixed t_f. "
        "Measured: cost, final time, solve effort and the open-loop replay error of each "
        "reference; judged by the paper's costs, agreement of the methods warm-started in one "
        "basin, multi-start optima and the mesh at which the replay error meets its tolerance.")
    directory = config.study_dir(NAME)
    rows, references = _solve_all(config, result, directory)
    result.tables += split_table(
        "References by every method at N = 20 (paper Tables 2.2-2.4)", COLUMNS, rows,
        ["problem", "objective", "method"], REFERENCE_PARTS, significant=SIGNIFICANT,
        note=f"Objective: integral u^2 + {TIME_WEIGHT} t_f with free t_f, and min-effort with "
             "t_f fixed to the paper's value. |u| <= 5 for all three problems (the paper bounds "
             "u for the pendulum only). paper_cpu_s: OptimTraj/MATLAB on an i7-8565U (its "
             "collocation or multiple-shooting figure); paper/ours divides it by our build + "
             "solve time (single solve; medians in studies.bench.trajopt). Iterations are "
             "SNOPT major iterations.")
    _headline(result, references)
    result.tables.append(_agreement(config, result, references))
    mesh_table, series = _mesh_study(config, result,
                                     references[("pendulum_swing_up", False, "collocation")])
    result.tables.append(mesh_table)
    result.tables.extend(_multistart(config, result))
    result.tables.append(_refinement(config, result))
    for name in PROBLEMS:
        problem = make_problem(name)
        chosen = {label: references[(name, False, label)] for label in METHODS
                  if (name, False, label) in references}
        path = directory / f"{name}_references.png"
        _plot_problem(path, name, chosen, problem.plant)
        result.figures.append((path, f"{name}: states, phase portrait and control by each "
                                     f"method (free t_f), with the open-loop replay"))
    path = directory / "mesh_study.png"
    _plot_mesh(path, series)
    result.figures.append((path, "Mesh study: cost, t_f and replay error against N"))
    result.notes.append("Single shooting is not run on the 3-state system: it fails (SNOPT "
                        "infeasible) from the straight line and from the collocation reference.")
    result.notes.append("Method options: " + "; ".join(
        f"{label}: {dataclasses.asdict(options)}" for label, options in METHODS.items()))
    return result


def main(argv: Sequence[str] | None = None) -> int:
    return study_main(NAME, TITLE, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
