"""The chapter-2 study in quick mode: it runs, its checks pass, its outputs exist."""

import json

import numpy as np
import pytest

from studies.chapter2 import study as chapter2
from studies.harness.cli import run_study
from studies.harness.config import StudyConfig
from studies.harness.results import MAX_COLUMNS, merge_records
from systems.trajopt import Reference
from systems.trajopt.catalog import PROBLEMS

pytestmark = pytest.mark.slow  # the module runs the study once for all its tests


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    config = StudyConfig(out_dir=out, seed=5, quick=True)
    return run_study(chapter2.NAME, chapter2.run, config), out


def test_quick_run_passes_its_checks(quick_run):
    result, _ = quick_run
    failed = [f"{c.name}: {c.detail}" for c in result.checks if not c.passed]
    assert not failed
    names = " ".join(c.name for c in result.checks)
    for name in PROBLEMS:
        assert f"{name} collocation: reaches the goal" in names
        assert f"{name}: methods agree on the cost" in names
    assert "mesh study" in names


def test_outputs_exist(quick_run):
    result, out = quick_run
    directory = out / chapter2.NAME
    summary = json.loads((directory / "summary.json").read_text())
    assert summary["passed"] and summary["quick"]
    assert len(result.figures) == len(PROBLEMS) + 1
    for path, caption in result.figures:
        assert path.exists() and path.stat().st_size > 10_000 and caption
    parts = [t for t in result.tables if t.title.startswith("References by every method")]
    assert len(parts) == 3 and all(len(t.columns) <= MAX_COLUMNS for t in parts)
    main_table = merge_records(parts)
    assert set(main_table[0]) == set(chapter2.COLUMNS)
    assert {r["method"] for r in main_table} >= {"collocation", "legendre_D3",
                                                  "multiple_shooting", "single_shooting"}
    for record in main_table:
        assert record["success"]
        assert record["paper/ours"] > 0 and record["iterations"] > 0
    reference = Reference.load(directory / "references" / "pendulum_swing_up_collocation.npz")
    np.testing.assert_allclose(reference.x_final, [np.pi, 0.0], atol=1e-6)


def test_failed_check_fails_the_study(monkeypatch, tmp_path):
    """A replay bound that nothing meets must fail the run, not pass silently."""
    monkeypatch.setattr(chapter2, "REPLAY_BOUND", dict.fromkeys(chapter2.REPLAY_BOUND, 1e-12))
    monkeypatch.setattr(chapter2, "PROBLEMS", {"pendulum_swing_up": PROBLEMS["pendulum_swing_up"]})
    monkeypatch.setattr(chapter2, "_mesh_study", lambda config, result, seed: (
        chapter2.Table("mesh", ["x"], []), {}))
    monkeypatch.setattr(chapter2, "_multistart", lambda config, result: [])
    monkeypatch.setattr(chapter2, "_refinement", lambda config, result: chapter2.Table(
        "refinement", ["x"], []))
    monkeypatch.setattr(chapter2, "_plot_problem", lambda *args: None)
    monkeypatch.setattr(chapter2, "_plot_mesh", lambda *args: None)
    result = chapter2.run(StudyConfig(out_dir=tmp_path, quick=True))
    assert not result.passed


def test_multistart_and_refinement_tables(quick_run):
    result, _ = quick_run
    titles = [t.title for t in result.tables]
    assert any(t.startswith("Multi-start: the best local optimum") for t in titles)
    assert any(t.startswith("Mesh refinement") for t in titles)
    names = " ".join(c.name for c in result.checks)
    assert "multi-start no worse than the straight-line start" in names
    assert "mesh refinement reaches replay error" in names


def test_a_failed_reference_fails_the_study(monkeypatch, tmp_path):
    """A reference whose quality is "failed" (here: a replay tolerance nothing meets) must stop
    the study, not pass with a warning."""
    from systems.trajopt import CollocationOptions, SolverOptions

    strict = SolverOptions(replay_tolerance=1e-14, replay_failure=1e-14)
    monkeypatch.setattr(chapter2, "METHODS", {"collocation": CollocationOptions(strict)})
    monkeypatch.setattr(chapter2, "PROBLEMS", {"pendulum_swing_up": PROBLEMS["pendulum_swing_up"]})
    monkeypatch.setattr(chapter2, "_mesh_study", lambda config, result, seed: (
        chapter2.Table("mesh", ["x"], []), {}))
    monkeypatch.setattr(chapter2, "_multistart", lambda config, result: [])
    monkeypatch.setattr(chapter2, "_refinement", lambda config, result: chapter2.Table(
        "refinement", ["x"], []))
    monkeypatch.setattr(chapter2, "_plot_problem", lambda *args: None)
    monkeypatch.setattr(chapter2, "_plot_mesh", lambda *args: None)
    monkeypatch.setattr(chapter2, "_agreement", lambda config, result, refs: chapter2.Table(
        "agreement", ["x"], []))
    result = chapter2.run(StudyConfig(out_dir=tmp_path, quick=True))
    failed = [c for c in result.checks if not c.passed]
    assert failed and all("quality not failed" in c.name for c in failed)
