"""The trajectory-optimization benchmark in quick mode writes its records beside CasADi's."""

import json

import pytest

from studies import bench_trajopt
from studies.casadi_baseline import casadi_version
from studies.common import StudyConfig, run_study

REQUIRED = {"problem", "objective", "method", "N", "D", "build_s", "solve_s", "iterations", "t_f",
            "cost", "replay_error", "quality", "success"}
PROBLEM_NAMES = {"pendulum_swing_up", "pendulum_moving_start", "nonlinear3d_transfer",
                 "cartpole_swing_up"}


def test_quick_benchmark_writes_records(tmp_path):
    result = run_study(bench_trajopt.NAME, bench_trajopt.run,
                       StudyConfig(out_dir=tmp_path, quick=True))
    assert result.passed
    records = json.loads((tmp_path / "benchmarks" / "trajopt.json").read_text())
    assert isinstance(records, list)
    assert len(records) == len(bench_trajopt.cases(quick=True))
    assert {r["problem"] for r in records} == PROBLEM_NAMES
    for record in records:
        assert REQUIRED <= set(record)
        assert record["success"] and len(record["solve_runs_s"]) >= 5
        assert record["iterations"] > 0 and record["objective"] == "fixed t_f"
        assert record["method"] in bench_trajopt.METHODS
        assert record["N"] == (40 if record["problem"] == "cartpole_swing_up" else 20)
        if casadi_version() is not None:
            assert record["casadi"]["success"] and record["ratio"] > 0
            if record["same_optimum"]:
                assert record["cost"] == pytest.approx(record["casadi"]["cost"], rel=1e-4)


def test_without_casadi_the_benchmark_says_so(tmp_path, monkeypatch):
    monkeypatch.setattr(bench_trajopt, "casadi_version", lambda: None)
    monkeypatch.setattr(bench_trajopt, "cases", lambda quick: [
        ("pendulum_swing_up", True, "collocation")])
    result = bench_trajopt.run(StudyConfig(out_dir=tmp_path, quick=True))
    assert result.passed
    assert any("casadi cannot be imported" in note for note in result.notes)
    record = json.loads((tmp_path / "benchmarks" / "trajopt.json").read_text())[0]
    assert "casadi" not in record and record["casadi_version"] is None
