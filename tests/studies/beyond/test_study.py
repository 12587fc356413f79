"""The beyond study in quick mode: it runs, its checks pass, its outputs exist and reload."""

import json

import numpy as np
import pytest

from studies import STUDIES
from studies.beyond import study as beyond
from studies.beyond.cart_pole import FORCE_LIMIT, textbook_cart_pole
from studies.beyond.common import (
    MC_COLUMNS,
    MC_PARTS,
    MIN_SUCCESS_RATE,
    REFERENCE_COLUMNS,
    REFERENCE_PARTS,
    sizes,
)
from studies.harness.cli import run_study
from studies.harness.config import StudyConfig
from studies.harness.results import MAX_COLUMNS, merge_records
from systems.abcd import Controller, verify_controller
from systems.abcd.catalog import CART_POLE_DISTURBANCE as DISTURBANCE
from systems.errors import IdentityMismatchError
from systems.lqr.tracker import TwoStageTracker
from systems.plants.cart_pole import cart_pole_sdf as cart_pole_plant
from tests.studies.replays import assert_replays_recorded

pytestmark = [pytest.mark.timeout(900),  # a hang guard: the study runs about a minute
              pytest.mark.slow]  # the module runs the study once for all its tests

EXPECTED_FIGURES = 8
"""References (cart-pole, acrobot, quadrotor), runs (cart-pole, acrobot, quadrotor), the
cart-pole funnel, the 4-D closed loops; see studies/beyond/figures.py."""


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    config = StudyConfig(out_dir=out, seed=5, quick=True)
    return run_study(beyond.NAME, beyond.run, config), out / beyond.NAME


def _records(result, title_start: str, parts: int) -> list[dict]:
    """The records of the table split into ``parts`` tables whose titles start so."""
    tables = [t for t in result.tables if t.title.startswith(title_start)]
    assert len(tables) == parts, [t.title for t in result.tables]
    assert all(len(t.columns) <= MAX_COLUMNS for t in tables)
    return merge_records(tables)


def test_the_study_is_in_the_main_job():
    assert ("beyond", "studies.beyond.study") in STUDIES


def test_the_main_jobs_monte_carlo_batches_are_small_and_tolerate_one_failure_at_most_1pc():
    """The main job's trackers run 200 (quadrotor 100) initial states, not 1000: enough that
    the unchanged success-rate check allows one failed run, few enough for the job's budget."""
    full = sizes(False)
    batches = (full.cart_pole_runs, full.acrobot_runs, full.quadrotor_runs)
    assert batches == (200, 200, 100)
    assert all(runs * (1.0 - MIN_SUCCESS_RATE) >= 1.0 - 1e-9 for runs in batches)
    assert MIN_SUCCESS_RATE == 0.99 and full.roa_samples == 15 and full.roa_steps == 6


def test_quick_run_passes_every_check(quick_run):
    result, _ = quick_run
    failed = [f"{c.name}: {c.detail}" for c in result.checks if not c.passed]
    assert not failed
    names = " | ".join(c.name for c in result.checks)
    for part in ("cart_pole.sdf (from_multibody) equals the textbook",
                 "saturated tracker converges", "verify_controller finds no violation",
                 "(w: vertex): every run stays in the tube", "stage-1 LQR (saturated) takes over",
                 "no sampled Jacobian entry exceeds the derived L(u)",
                 "Acrobot.urdf (from_multibody) give the same f",
                 "with Acrobot.urdf in the loop end in the same states",
                 "12-D abstraction (11 cells per side) is refused",
                 "PendulumPlant's derived L equals the paper's hand bound"):
        assert part in names, part


def test_each_replay_is_recorded_in_the_study_directory(quick_run):
    result, directory = quick_run
    assert_replays_recorded(result, directory, 3)


def test_every_reference_is_solved_and_free_time_is_free(quick_run):
    result, _ = quick_run
    rows = _records(result, "References by multi-start", len(REFERENCE_PARTS))
    assert set(rows[0]) == set(REFERENCE_COLUMNS)
    kinds = {(r["plant"], r["method"], r["t_f"]) for r in rows}
    for method in ("multiple shooting", "collocation"):
        for mode in ("fixed", "free"):
            assert ("cart-pole", method, mode) in kinds
    assert ("acrobot", "multiple shooting", "fixed") in kinds
    assert {("quadrotor", "collocation", "fixed"), ("quadrotor", "multiple shooting", "fixed")} \
        <= kinds
    for row in rows:
        assert row["quality"] == "solved", row
        assert row["max |u|"] <= FORCE_LIMIT
        expected_t_f = 2.5 if row["plant"] == "cart-pole" else 3.0
        if row["t_f"] == "fixed":
            assert row["t_f s"] == pytest.approx(expected_t_f)
        else:
            assert 1.5 <= row["t_f s"] <= 4.0 and row["t_f s"] != pytest.approx(2.5)


def test_monte_carlo_rows_converge_and_the_saturated_loop_stays_in_the_box(quick_run):
    result, _ = quick_run
    rows = _records(result, "Closed-loop Monte-Carlo of the trackers", len(MC_PARTS))
    assert set(rows[0]) == set(MC_COLUMNS)
    assert {r["plant"] for r in rows} == {"cart-pole", "acrobot", "quadrotor"}
    for row in rows:
        assert row["errors"] == 0, row
        if "unsaturated" not in row["experiment"]:
            assert row["success rate"] >= 0.99, row
    saturated = [r for r in rows if "(saturated)" in r["experiment"]]
    assert len(saturated) == 1 and saturated[0]["max |u|"] <= FORCE_LIMIT + 1e-9


def test_outputs_reload_and_bind_only_to_their_plant(quick_run):
    result, directory = quick_run
    summary = json.loads((directory / "summary.json").read_text())
    assert summary["passed"] and summary["quick"] and summary["metadata"]["seed"] == 5
    assert len(result.figures) == EXPECTED_FIGURES
    for path, caption in result.figures:
        assert path.exists() and path.stat().st_size > 1000 and caption
    plant = cart_pole_plant()
    tracker = TwoStageTracker.load(directory / "cart_pole_tracker.npz")
    tracker.check_plant(plant)
    controller = Controller.load(directory / "cart_pole_abcd_controller.npz")
    controller.check_plant(plant)
    from systems.plants import Plant

    unlimited = Plant.from_multibody("package://drake/examples/multibody/cart_pole/cart_pole.sdf")
    assert not np.isfinite(unlimited.input_box.upper).any()  # the SDF has no effort limit
    with pytest.raises(IdentityMismatchError):
        controller.check_plant(unlimited)


def test_the_saved_controller_verifies_again_with_other_points(quick_run):
    """verify_controller on the reloaded controller, over its own grid, another seed."""
    _, directory = quick_run
    controller = Controller.load(directory / "cart_pole_abcd_controller.npz")
    check = verify_controller(cart_pole_plant(), controller.grid, controller, samples=200,
                              disturbance=DISTURBANCE, rng=np.random.default_rng(99))
    # The grid's domain contains the tube; winning cells lie in the tube, so nothing may fail.
    assert check.checked == 200 and check.violations == 0, check.summary()


def test_headline_rows_say_they_are_beyond_the_paper(quick_run):
    result, _ = quick_run
    experiments = [row[0] for row in result.headline]
    assert any("cart_pole.sdf" in e for e in experiments)
    assert any("4-D abstraction" in e for e in experiments)
    assert any("acrobot" in e for e in experiments) and any("quadrotor" in e for e in experiments)
    pendulum = [row for row in result.headline if "eq. 4.3.1" in row[0]]
    assert len(pendulum) == 2
    for _, _, hand, derived, ratio in pendulum:
        assert derived == pytest.approx(hand, rel=1e-9) and ratio == pytest.approx(1.0)
    for row in result.headline:
        if "eq. 4.3.1" not in row[0]:
            assert row[2] == "not in the paper"


def test_textbook_cart_pole_is_the_sdf_at_the_upright():
    """Independent of the study: linearization at (0, pi, 0, 0) by hand from the textbook."""
    plant = cart_pole_plant()
    A, B = plant.linearize([0.0, np.pi, 0.0, 0.0], [0.0])
    m_c, m_p, l, g = 10.0, 1.0, 0.5, 9.81
    np.testing.assert_allclose(A[2:, 1], [m_p * g / m_c, (m_c + m_p) * g / (l * m_c)], rtol=1e-12)
    np.testing.assert_allclose(B[2:, 0], [1.0 / m_c, 1.0 / (l * m_c)], rtol=1e-12)
    x = np.array([0.3, 2.0, -0.5, 1.5])
    np.testing.assert_allclose(plant.f(x, [7.0]), textbook_cart_pole(x, [7.0]), rtol=1e-13)


def test_the_lookup_controller_runs_name_both_verdicts(quick_run):
    """The sampled guarantee and the continuous-time success are two columns, never one."""
    result, _ = quick_run
    table = next(t for t in result.tables if t.title.startswith("Cart-pole 4-D: disturbed"))
    sampled = table.columns.index("sampled guarantee met (reach-avoid at t = k tau)")
    success = table.columns.index("success (continuous time)")
    for row in table.rows:
        assert row[sampled] == 1.0 and row[success] <= row[sampled]
    checks = [c for c in result.checks if c.name.startswith("cart-pole 4-D (w:")]
    assert checks and all("t = k tau only" in c.name for c in checks)
