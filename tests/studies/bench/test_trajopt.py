"""The trajectory-optimization benchmark in quick mode writes its records beside CasADi's."""

import json

import pytest

from studies.bench import trajopt as bench_trajopt
from studies.bench.casadi_baseline import casadi_version
from studies.bench.trajopt_default import COLUMNS as DEFAULT_COLUMNS
from studies.bench.trajopt_default import measure_default
from studies.harness.cli import run_study
from studies.harness.config import StudyConfig
from studies.harness.results import MAX_COLUMNS, merge_records
from systems.trajopt import CollocationOptions
from systems.trajopt.catalog import make_problem

REQUIRED = {"problem", "objective", "method", "N", "D", "build_s", "solve_s", "iterations", "t_f",
            "cost", "replay_error", "quality", "success"}
PROBLEM_NAMES = {"pendulum_swing_up", "pendulum_moving_start", "nonlinear3d_transfer",
                 "cartpole_swing_up"}


@pytest.mark.slow
def test_quick_benchmark_writes_records(tmp_path):
    result = run_study(bench_trajopt.NAME, bench_trajopt.run,
                       StudyConfig(out_dir=tmp_path, quick=True))
    assert result.passed
    assert any(note.startswith("Drake's per-binding floor: ") for note in result.notes)
    parts = [t for t in result.tables if t.title.startswith("Solve time beside CasADi")]
    assert len(parts) == len(bench_trajopt.COLUMN_PARTS)
    assert all(len(t.columns) <= MAX_COLUMNS for t in result.tables)
    merged = merge_records(parts)  # every value of the one 22-column table, none dropped
    assert len(merged) == len(bench_trajopt.cases(quick=True))
    assert list(merged[0]) == bench_trajopt.KEY_COLUMNS + [
        c for _, part in bench_trajopt.COLUMN_PARTS for c in part]
    assert set(merged[0]) == set(bench_trajopt.COLUMNS)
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


def _record(ours_ms, evaluation_ms, exact_ms, lm_ms):
    return {"problem": "p", "objective": "fixed t_f", "method": "collocation",
            "solve_s": ours_ms / 1e3, "solver_and_drake_s": (ours_ms - evaluation_ms) / 1e3,
            "ratio": ours_ms / exact_ms, "iterations": 20,
            "casadi": {"solve_s": exact_ms / 1e3, "iterations": 10, "success": True},
            "casadi_limited_memory": {"solve_s": lm_ms / 1e3, "success": True}}


def test_the_limit_verdict_separates_evaluation_from_the_drake_floor():
    assert bench_trajopt.limit_verdict(_record(9.0, 5.0, 5.0, 12.0)) == "met"
    # 30 ms of which 22 in callbacks: 8 ms without them, under 2 x 5 ms
    assert bench_trajopt.limit_verdict(_record(30.0, 22.0, 5.0, 12.0)) == "evaluation"
    # 30 ms of which 10 in callbacks: 20 ms without them, above 2 x 5 ms
    assert bench_trajopt.limit_verdict(_record(30.0, 10.0, 5.0, 12.0)) == "Drake floor"


def test_the_limits_table_counts_verdicts_and_hessian_bound_cases():
    records = [_record(9.0, 5.0, 5.0, 12.0), _record(30.0, 10.0, 5.0, 8.0),
               {"problem": "q", "method": "single_shooting", "success": True}]
    table = bench_trajopt._limits_table(records)
    assert [row[-1] for row in table.rows] == ["met", "Drake floor"]
    assert table.rows[0][5] == pytest.approx(12.0 / 5.0)
    assert "1 met, 0 evaluation, 1 Drake floor of 2 cases" in table.note
    assert "above 2 on 1 of 2 cases" in table.note
    assert bench_trajopt._limits_table(records[2:]) is None


def test_the_binding_floor_is_a_time_per_call():
    floor = bench_trajopt.binding_call_floor(repeats=1)
    assert 0.0 < floor < float("inf")


def test_the_default_start_row_sets_the_default_beside_one_solve():
    problem = make_problem("pendulum_swing_up", 10, fixed_time=True)
    values = measure_default(problem, "collocation", CollocationOptions(), 1)
    row = dict(zip(DEFAULT_COLUMNS, values, strict=True))
    assert row["default cost"] <= row["line cost"] + 1e-9
    assert row["default start"] in ("straight line", "held")
    assert row["default / line"] == pytest.approx(row["default s"] / row["line s"])
