"""The chapter-3 study in quick mode: it runs, its checks pass, its outputs exist."""

import json

import numpy as np
import pytest

from studies.chapter3 import lqg
from studies.chapter3 import study as chapter3
from studies.harness.cli import run_study
from studies.harness.config import StudyConfig
from studies.harness.results import merge_records
from systems.lqr.tracker import TwoStageTracker
from tests.studies.replays import assert_replays_recorded

pytestmark = pytest.mark.slow  # the module runs the study once for all its tests


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    config = StudyConfig(out_dir=out, seed=11, quick=True)
    return run_study(chapter3.NAME, chapter3.run, config), out


def test_quick_run_passes_its_checks(quick_run):
    result, _ = quick_run
    failed = [f"{c.name}: {c.detail}" for c in result.checks if not c.passed]
    assert not failed
    names = " ".join(c.name for c in result.checks)
    for problem in chapter3.PROBLEMS:
        assert f"{problem.name}: S_stage1 equals paper" in names
        for _, input_kind in chapter3.INPUT_KINDS:
            assert f"{problem.name} many, {input_kind}: success rate" in names


def test_outputs_exist(quick_run):
    result, out = quick_run
    directory = out / chapter3.NAME
    summary = json.loads((directory / "summary.json").read_text())
    assert summary["passed"] and summary["quick"]
    assert len(result.figures) == 5 * len(chapter3.PROBLEMS) + 1  # + the LQG estimation errors
    for path, caption in result.figures:
        assert path.exists() and path.stat().st_size > 1000 and caption
    for problem in chapter3.PROBLEMS:
        tracker = TwoStageTracker.load(directory / f"{problem.name}_tracker.npz")
        np.testing.assert_allclose(tracker.S_stage1, problem.paper_S, atol=chapter3.S_AGREEMENT)


def test_lqg_section_compares_the_filter_the_raw_measurement_and_the_exact_state(quick_run):
    result, _ = quick_run
    table = next(t for t in result.tables if t.title.startswith("LQG tracking on the angle"))
    rows = {row["controller fed"]: row for row in table.to_records()}
    assert set(rows) == set(lqg.LABELS.values())
    kalman, raw = rows[lqg.LABELS["kalman"]], rows[lqg.LABELS["raw"]]
    assert kalman["RMS estimation error median"] < raw["RMS estimation error median"]
    assert [c for c in result.checks if c.name.startswith("LQG pendulum")]


def test_each_replay_is_recorded_in_the_study_directory(quick_run):
    result, out = quick_run
    assert_replays_recorded(result, out / chapter3.NAME, 3)


def test_tables_hold_every_experiment(quick_run):
    result, _ = quick_run
    titles = [t.title for t in result.tables]
    parts = [t for t in result.tables if t.title.startswith(chapter3.MC_TABLE_TITLE + ": ")]
    assert len(parts) == len(chapter3.MC_PARTS)
    monte_carlo = merge_records(parts)
    assert len(monte_carlo) == 3 * 2 * len(chapter3.PROBLEMS)  # kinds x input kinds
    assert set(monte_carlo[0]) == set(chapter3.MC_COLUMNS)
    for row in monte_carlo:
        assert row["success rate"] >= chapter3.MIN_SUCCESS_RATE
        if row["input"] == "|u| <= 5":
            assert row["max |u|"] <= chapter3.INPUT_LIMIT and row["max |u| - 5"] == 0.0
            assert row["runs with |u| > 5"].startswith("0/")
    region = result.tables[titles.index("Region of attraction along the reference (beyond the "
                                        "paper)")]
    for row in region.to_records():
        for column in ("r unsaturated", "r with |u| <= 5"):
            value = row[column]
            radius = float(value.removeprefix(">= ")) if isinstance(value, str) else value
            assert radius >= 0.0
