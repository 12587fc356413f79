"""The LQR-versus-ABCD study: its judge on runs built by hand, its cases, and a quick run."""

import numpy as np
import pytest

from diagrams.abcd_loop import CellRegion
from diagrams.monte_carlo.records import INPUT_SIGNAL, STATE_SIGNAL, LoggedSignal, RunRecord
from studies import STUDIES
from studies.compare import study as compare
from studies.compare.cases import CART_POLE, CASE_NAMES, AbcdVariant, comparison_case
from studies.compare.designs import design_record, lqr_record
from studies.compare.judge import TubeJudge
from studies.compare.lqr import design_lqr, shifted_tracker
from studies.compare.output_feedback import NOISY_CASES
from studies.compare.runs import winning_ball_radius
from studies.compare.study import _check_follows
from studies.compare.tables import design_row
from studies.harness.cli import run_study
from studies.harness.config import StudyConfig
from studies.harness.metadata import environment_metadata
from studies.harness.report import write_markdown
from studies.harness.results import MAX_COLUMNS, StudyResult, merge_records
from systems.abcd import Controller, UniformGrid
from systems.abcd.catalog import CART_POLE_DISTURBANCE as DISTURBANCE
from systems.abcd.catalog import CART_POLE_ETA as ETA
from systems.abcd.catalog import CART_POLE_TAU, CART_POLE_TUBE_SIZES
from systems.abcd.diagnostics.measures import tube_connectivity
from systems.box import Box
from systems.errors import IdentityMismatchError, ParameterError
from systems.lqr import TwoStageTracker
from systems.plants import Pendulum
from systems.plants.cart_pole import cart_pole_sdf as cart_pole_plant
from systems.trajopt.catalog import CART_POLE_SDF_FINAL_TIME as FINAL_TIME
from systems.trajopt.catalog import CART_POLE_SDF_TRACKER_WEIGHTS, cart_pole_sdf_reference
from tests.studies.replays import assert_replays_recorded

TAU = 0.1
QUICK = CART_POLE_TUBE_SIZES[True]
BEYOND_Q = CART_POLE_SDF_TRACKER_WEIGHTS[0]


def line_judge() -> TubeJudge:
    """A tube of cells |x2| <= 0.25 around x1 in [0, 1]; the goal x1 >= 0.8."""
    grid = UniformGrid.from_box(Box([0.0, -0.5], [1.0, 0.5]), [0.1, 0.1])
    centers = grid.centers()
    domain = np.abs(centers[:, 1]) <= 0.25
    goal = domain & (centers[:, 0] >= 0.8)
    s = np.linspace(0.0, 1.0, 101)
    return TubeJudge(tau=TAU, domain=CellRegion(grid, domain), goal=CellRegion(grid, goal),
                     reference_times=s, reference_states=np.column_stack([s, 0.0 * s]),
                     delta=np.array([0.25, 0.25]), goal_center=np.array([0.9, 0.0]),
                     goal_half_width=np.array([0.1, 0.25]), window=1.0)


def record(x2_of_s, duration=1.0, speed=1.0) -> RunRecord:
    s = np.linspace(0.0, duration, 201)
    x = np.vstack([speed * s, x2_of_s(s)])
    return RunRecord(0, 0.0, duration, x[:, 0], x[:, -1], {
        STATE_SIGNAL: LoggedSignal(s, x), INPUT_SIGNAL: LoggedSignal(s, np.ones((1, s.size)))})


def test_the_judge_scores_samples_steps_goal_and_effort():
    judge = line_judge()
    inside = judge(record(lambda s: 0.0 * s))
    m = dict(zip(judge.metric_names, inside.metrics, strict=True))
    assert inside.success and m["in_tube_samples"] == m["in_tube_dense"] == 1.0
    assert m["goal_time_s"] == pytest.approx(0.8) and m["effort"] == pytest.approx(1.0)
    assert m["tracking_max"] == pytest.approx(0.0, abs=1e-12)
    # out of the tube between the samples 0.3 and 0.4 only: the dense check catches it
    bump = judge(record(lambda s: np.where(np.abs(s - 0.35) < 0.02, 0.4, 0.0)))
    m = dict(zip(judge.metric_names, bump.metrics, strict=True))
    assert not bump.success and m["in_tube_samples"] == 1.0 and m["in_tube_dense"] == 0.0
    # after the goal nothing counts (a reach guarantee ends there)
    late = judge(record(lambda s: np.where(s > 0.85, 0.4, 0.0)))
    assert late.success


def test_the_badness_exceeds_one_exactly_when_a_run_fails():
    judge = line_judge()
    assert judge.badness(record(lambda s: 0.1 + 0.0 * s)) == pytest.approx(0.4)
    assert judge.badness(record(lambda s: 0.0 * s + 0.3)) == pytest.approx(1.2)
    slow = record(lambda s: 0.0 * s, speed=0.5)  # never reaches x1 >= 0.8
    assert not judge(slow).success and judge.badness(slow) > 1.0


@pytest.mark.slow
def test_the_paper_pendulum_tube_has_gaps_that_the_connected_case_closes():
    paper = comparison_case("pendulum_w", quick=False)
    connected = comparison_case("pendulum_w_connected", quick=False)
    gaps = tube_connectivity(paper.tube, paper.tau, paper.setup.reference)
    closed = tube_connectivity(connected.tube, connected.tau, connected.setup.reference)
    assert not gaps.connected and gaps.reference_outside > 0
    assert closed.connected and closed.reference_outside == 0.0
    assert closed.node_spacing < gaps.node_spacing == pytest.approx(paper.tau)


def test_the_unicycle_has_no_two_stage_design_and_says_why():
    case = comparison_case("unicycle_w", quick=True)
    variant = case.lqr_variants[0]
    design = design_lqr(case, variant)
    assert "no two-stage design" in design.note and "controllability rank 2 < n = 3" in design.note
    tracker = design.tracker
    s = 0.5 * case.window
    x_ref = tracker.x_ref.value(s).reshape(-1)
    assert np.allclose(tracker.control(s, x_ref), tracker.u_ref.value(s).reshape(-1), atol=1e-6)
    u = tracker.control(s, x_ref + np.array([0.05, 0.0, 0.0]))
    assert u[1] > 0  # off to the right (x1 > 0) while heading +x2: turn left, omega > 0


def test_a_shifted_tracker_is_the_same_law_on_run_time():
    case = comparison_case("pendulum_w", quick=True)
    design = design_lqr(case, case.lqr_variants[1])
    original = shifted_tracker(design.tracker, -case.t_start)
    x = case.tube.node_states[0] + 0.003
    assert np.allclose(design.tracker.control(0.1, x), original.control(case.t_start + 0.1, x))


def _hand_controller(half_width: float) -> Controller:
    """Winning cells: the centres within ``half_width`` of (0.5, 0.5) on a 10 x 10 grid."""
    grid = UniformGrid.from_box(Box([0.0, 0.0], [1.0, 1.0]), [0.1, 0.1])
    cells = np.flatnonzero(np.all(np.abs(grid.centers() - 0.5) <= half_width + 1e-9, axis=1))
    return Controller("reach", grid, np.array([[0.0]]), 0.1, cells,
                      np.zeros(cells.size, dtype=np.int32),
                      np.full(cells.size, -1, dtype=np.int32),
                      np.zeros((cells.size, 1), dtype=bool), np.array([0.0]))


def test_the_certified_ball_of_a_hand_made_controller():
    controller = _hand_controller(0.2)
    # the winning cells cover [0.25, 0.75]^2: from the centre, 0.25 to the nearest losing cell
    assert winning_ball_radius(controller, np.array([0.5, 0.5])) == pytest.approx(0.25)
    assert winning_ball_radius(controller, np.array([0.05, 0.05])) == 0.0


@pytest.fixture(scope="module")
def cart_pole_reference():
    """The beyond study's swing-up at quick sizes (fixed t_f, multiple shooting)."""
    return cart_pole_sdf_reference(cart_pole_plant(), QUICK.reference_starts,
                                   QUICK.reference_workers).best


def test_the_cart_pole_case_is_the_beyond_studys_tube_problem(cart_pole_reference):
    case = comparison_case(CART_POLE, quick=True, reference=cart_pole_reference)
    reference = case.setup.reference
    assert reference is cart_pole_reference and reference.t_f == pytest.approx(FINAL_TIME)
    assert case.lqr_reference is reference  # the trackers track the same swing-up
    tube = case.tube
    np.testing.assert_allclose(tube.delta, QUICK.radius_cells * ETA)
    assert case.t_start == pytest.approx(FINAL_TIME - QUICK.window)
    assert case.window == pytest.approx(QUICK.window)
    np.testing.assert_allclose(tube.node_states[0], reference.x(case.t_start).reshape(-1),
                               atol=1e-12)
    np.testing.assert_array_equal(case.setup.domain, np.flatnonzero(tube.domain))
    assert case.tau == CART_POLE_TAU
    np.testing.assert_array_equal(case.disturbance_bound, DISTURBANCE)
    assert [v.name for v in case.lqr_variants] == ["lqr_beyond", "lqr_bryson"]
    np.testing.assert_array_equal(case.lqr_variants[0].Q, BEYOND_Q)
    np.testing.assert_allclose(np.diag(case.lqr_variants[1].Q), 1.0 / tube.delta**2)
    assert case.controllers == ("lqr_beyond", "lqr_bryson", "abcd", "abcd_inter")


def test_a_case_refuses_a_reference_it_cannot_use(cart_pole_reference):
    with pytest.raises(ParameterError, match="builds its own reference"):
        comparison_case("pendulum_w", quick=True, reference=cart_pole_reference)
    foreign = cart_pole_reference.with_diagnostics(
        plant_identity=Pendulum(input_limit=4.0).identity())
    with pytest.raises(IdentityMismatchError):
        comparison_case(CART_POLE, quick=True, reference=foreign)
    with pytest.raises(ParameterError, match="unknown case"):
        comparison_case("cart_pole_w_connected", quick=True)


def test_a_design_process_uses_the_reference_it_is_given(cart_pole_reference, tmp_path):
    path = cart_pole_reference.save(tmp_path / "reference.npz")
    record = design_record(CART_POLE, "lqr_beyond", True, tmp_path / "tracker.npz",
                           reference_path=path)
    assert "the beyond study's cart-pole weights" in record["note"]
    tracker = TwoStageTracker.load(tmp_path / "tracker.npz")
    t_start = FINAL_TIME - QUICK.window
    for s in (0.0, 0.1, QUICK.window):  # run time s = t - t_start
        np.testing.assert_allclose(tracker.x_ref.value(s).reshape(-1),
                                   cart_pole_reference.x(s + t_start).reshape(-1), atol=1e-9)


def test_the_full_cart_pole_case_adds_abcd_inter_on_the_finer_input_grid(cart_pole_reference):
    case = comparison_case(CART_POLE, quick=False, reference=cart_pole_reference)
    assert case.controllers[-3:] == ("abcd", "abcd_inter", "abcd_inter_fine")
    coarse, fine = case.abcd_setup("abcd_inter"), case.abcd_setup("abcd_inter_fine")
    assert not case.abcd_setup("abcd").options.abstraction.inter_sample
    assert coarse.options.abstraction.inter_sample and fine.options.abstraction.inter_sample
    fine_points, coarse_points = fine.input_grid.centers(), coarse.input_grid.centers()
    assert fine_points.shape[0] == 2 * coarse_points.shape[0] - 1  # every 5 N, every 10 N
    assert np.all(np.isin(coarse_points, fine_points))  # the finer alphabet holds the coarser
    assert fine.grid is coarse.grid and fine.tube is coarse.tube
    quick = comparison_case(CART_POLE, True, cart_pole_reference)
    assert "abcd_inter_fine" not in quick.controllers
    with pytest.raises(ParameterError, match="variant must be one of"):
        case.abcd_setup("lqr_beyond")


def test_a_variant_that_follows_the_diagnostics_is_checked_against_them():
    class Case:
        name = "hand"
        abcd_variants = (AbcdVariant("coarse", True), AbcdVariant("fine", True, (5.0,),
                                                                   follows="coarse"))

    def checks(binding, proposed, fine_half_width):
        result = StudyResult("t", "t")
        records = {"coarse": {"diagnostics": {"binding": binding, "binding_proposed": proposed}}}
        controllers = {"coarse": _hand_controller(0.2), "fine": _hand_controller(fine_half_width)}
        _check_follows(result, Case(), records, controllers)
        return [c.passed for c in result.checks]

    assert checks("inputs", [5.0], 0.3) == [True, True]
    assert checks("inputs", [4.0], 0.3) == [False, True]  # not the step proposed
    assert checks("tau", [0.02], 0.3) == [False, True]  # inputs were not the binding parameter
    assert checks("inputs", [5.0], 0.1) == [True, False]  # a cell of the coarse grid lost


@pytest.mark.slow
def test_compare_quick_writes_the_report_section(tmp_path):
    assert ("compare", "studies.compare.study") in STUDIES
    result = run_study(compare.NAME, compare.run, StudyConfig(out_dir=tmp_path, quick=True))
    assert result.passed, [c for c in result.checks if not c.passed]
    assert_replays_recorded(result, tmp_path / compare.NAME, 3)
    titles = [t.title for t in result.tables]
    cases = len(CASE_NAMES[True])  # and one table of certified sets per case
    assert titles[0].startswith("LQR, MPC and ABCD") and len(titles) == 8 + cases
    assert all(len(t.columns) <= MAX_COLUMNS for t in result.tables)
    runs = merge_records(result.tables[:2])
    controllers = {row["controller"] for row in runs}
    assert {"lqr_paper", "lqr_beyond", "lqr_bryson", "abcd", "abcd_inter", "mpc"} <= controllers
    assert {row["case"] for row in runs if row["controller"] == "mpc"} == {"pendulum_w", CART_POLE}
    assert all(row["compute per sample ms"] > 0 for row in runs)
    assert {row["case"] for row in runs} == {"pendulum_w", "unicycle_w", CART_POLE}
    assert {row["disturbance"] for row in runs} == {"none", "uniform", "vertex"}
    assert "max |u|" in runs[0] and "reach goal" in runs[0]
    worst = merge_records(result.tables[2:4])
    assert {row["controller"] for row in worst} == controllers
    assert all(row["evaluations"] > 0  # searched, never below w = 0
               and row["worst badness found"] >= row["badness with w = 0"] for row in worst)
    assert any("guarantee" in c.name for c in result.checks)
    # two figures per case (runs, certified sets), and the estimation errors of each noisy case
    assert all(path.exists() for path, _ in result.figures) and \
        len(result.figures) == 2 * cases + len(NOISY_CASES)
    certified = [r for t in result.tables if t.title.startswith("Certified sets")
                 for r in t.to_records()]
    by = {(r["case"], r["controller"], r["set"]): r for r in certified}
    assert by[("pendulum_w", "lqr_paper", "stage-1 region (SOS)")]["kind"] == "certified"
    assert by[("pendulum_w", "lqr_paper", "funnel at s = 0 (SOS)")]["radius |.|_delta"] > 0
    assert by[("unicycle_w", "lqr_bryson", "stage-1 region")]["kind"] == "absent"  # no equilibrium
    assert all(r["radius |.|_delta"] >= 0 for r in certified if r["set"] == "winning set")
    noisy = result.tables[-1].to_records()
    assert titles[-1].startswith("Under noise") and {(r["case"], r["controller"]) for r in noisy} \
        == {(c, k) for c in NOISY_CASES for k in ("lqr", "lqr_raw", "lqg")}
    assert any("3-sigma band" in c.name for c in result.checks)
    markdown = write_markdown([result], environment_metadata(0), tmp_path).read_text()
    assert f"## {compare.TITLE}" in markdown
    for title in titles:
        assert f"**{title}**" in markdown
    assert "| pendulum_w | lqr_bryson | vertex |" in markdown
    assert f"| {CART_POLE} | lqr_beyond | vertex |" in markdown
    cart_pole_checks = [c.name for c in result.checks if c.name.startswith(CART_POLE)]
    assert any("verify_controller finds no violation" in name for name in cart_pole_checks)


class _DesignProcessStarted(Exception):
    """Raised by the stand-in for ``run_design_in_subprocess``: a fresh process was asked for."""


@pytest.mark.slow
def test_lqr_designs_run_in_the_study_process_and_abcd_designs_in_a_fresh_one(tmp_path,
                                                                              monkeypatch):
    """An LQR design is a few Riccati solves: a fresh interpreter for it costs more than the
    design. ABCD designs keep their own process (their peak memory is the table's point)."""
    asked = []

    def fresh_process(case_name, controller, *args):
        asked.append(controller)
        raise _DesignProcessStarted(controller)

    monkeypatch.setattr(compare, "run_design_in_subprocess", fresh_process)
    case = comparison_case("pendulum_w", quick=True)
    config = StudyConfig(out_dir=tmp_path, quick=True)
    record, tracker = compare.designed(case, "lqr_paper", config, tmp_path / "designs", None)
    assert asked == [] and isinstance(tracker, TwoStageTracker)
    assert record["peak_rss_mb"] is None and record["fresh_process"] is False
    assert record["rss_after_mb"] > 0 and record["stored_bytes"] > 0
    row = design_row(case.name, "lqr_paper", record, "", 0.0, "sampled estimate")
    assert row[3] is None and row[4] == record["rss_after_mb"] - record["rss_before_mb"]
    with pytest.raises(_DesignProcessStarted):
        compare.designed(case, "abcd", config, tmp_path / "designs", None)
    assert asked == ["abcd"]
    with pytest.raises(ParameterError, match="unknown controller"):
        lqr_record(case, "lqr_beyond", tmp_path / "x.npz", fresh_process=False)


def test_the_main_jobs_sizes_run_every_class_with_fewer_draws():
    """The full sizes are the main job's: 20 initial states a case, 60 for the cart-pole (its
    abcd wins about one in eight, so some 7 winning states face every check), a worst-case
    search of 30 runs, a region of attraction of 3 bisection steps."""
    full = compare.SIZES[False]
    assert full.runs == 20 and full.worst.max_evaluations == 30 and full.roa_steps == 3
    assert compare.CASE_RUNS[CART_POLE][False] / 8 >= 6
    assert full.worst.segments == 8 and full.worst_starts == 1  # the search's resolution kept
