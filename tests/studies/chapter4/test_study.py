"""The chapter-4 study in quick mode: runs, writes its figures, passes its own checks."""

import json

import pytest

from studies.chapter4 import study as chapter4
from studies.harness.abcd_case_run import run_case
from studies.harness.cli import run_study
from studies.harness.config import StudyConfig
from studies.harness.results import MAX_COLUMNS, merge_records
from systems.abcd.catalog import case_names
from tests.studies.replays import assert_replays_recorded


@pytest.mark.slow
def test_chapter4_quick(tmp_path):
    result = run_study(chapter4.NAME, chapter4.run, StudyConfig(out_dir=tmp_path, quick=True))
    assert result.passed, [c for c in result.checks if not c.passed]
    names = [n for n in case_names(True) if n != "scots_vehicle_full_rk4"]
    verified = [c for c in result.checks if "verify_controller finds no violation" in c.name]
    assert len(verified) == len(names)
    assert all(c.detail.startswith("violations: 0 of ") for c in verified)
    assert any("reach-and-stay" in c.name for c in result.checks)
    assert all(path.exists() for path, _ in result.figures) and len(result.figures) == 5
    assert (tmp_path / "chapter4" / "summary.json").exists()
    assert (tmp_path / "chapter4" / "pendulum_controller.npz").exists()
    cases = _merged(result, "Abstraction and synthesis", 2)
    assert "winning cells (SCOTS: without target)" in cases[0] and len(cases[0]) == 17
    between = _merged(result, "Guarantees between", 2)
    assert [row["case"] for row in between] == ["pendulum_w", "unicycle_w", "scots_vehicle"]
    for label in ("steps outside domain (with)", "steps in avoid set (with)"):
        assert [row[label] for row in between] == [0, 0, 0]
    stay = next(t for t in result.tables if t.title.startswith("Reach versus reach-and-stay"))
    assert stay.rows[1][0] == "reach_stay" and stay.rows[1][4] == 1.0
    _both_verdicts_are_named(result)
    assert_replays_recorded(result, tmp_path / "chapter4", 5)
    specs = next(t for t in result.tables if t.title.startswith("Specifications beyond"))
    assert [row[0] for row in specs.rows] == ["vehicle_sequence", "unicycle_patrol"]
    assert sum("meets the specification" in c.name for c in result.checks) == 2


def _both_verdicts_are_named(result):
    """The Monte-Carlo table gives the continuous-time verdict and the sampled guarantee apart,
    and each check says which guarantee it holds its controller to."""
    mc = _merged(result, "Closed-loop Monte-Carlo", 2)
    assert list(mc[0])[chapter4.MC_STEPS_OUTSIDE] == "steps outside domain (between samples)"
    for row in mc:
        assert row["sampled guarantee met (t = k tau)"] == 1.0
        assert row["success (continuous time)"] <= row["sampled guarantee met (t = k tau)"]
        if row["success (continuous time)"] < 1.0:  # a crossing between samples, of a
            assert not row["case"].endswith("_inter")  # sampled controller only
            assert (row["steps outside domain (between samples)"]
                    + row["steps in avoid set (between samples)"]) > 0
    closed = [c for c in result.checks if "every closed-loop run" in c.name]
    assert closed and all("t = k tau only" in c.name or "_inter" in c.name for c in closed)
    assert all("success (continuous time)" in c.detail for c in closed)


def _merged(result, prefix: str, parts: int) -> list[dict]:
    """The records of the table split into ``parts`` tables whose titles start with prefix."""
    tables = [t for t in result.tables if t.title.startswith(prefix)]
    assert len(tables) == parts and all(len(t.columns) <= MAX_COLUMNS for t in tables)
    return merge_records(tables)


def test_case_records_hold_both_winning_conventions_and_the_verification():
    record = run_case("scots_vehicle", True, seed=3)
    json.dumps(record)  # plain data, as abcd.json stores it
    assert record["winning_cells"] - record["winning_cells_scots"] == record["target_cells"] > 0
    for key in ("cells", "inputs", "transitions", "bytes_per_transition", "abstraction_s",
                "synthesis_s", "peak_rss_mb"):
        assert key in record
    verification = record["verification"]
    assert verification["samples"] > 0 and verification["violations"] == 0
    assert verification["summary"].startswith("violations: 0 of ")
