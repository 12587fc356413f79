"""The MPC benchmark in quick mode: its records, the budgets it reports, the checks it makes."""

import json

import pytest

from studies import STUDIES
from studies.bench import mpc as bench_mpc
from studies.harness.cli import run_study
from studies.harness.config import StudyConfig


@pytest.mark.slow
def test_quick_benchmark_reports_solve_times_budgets_and_fallbacks(tmp_path):
    result = run_study(bench_mpc.NAME, bench_mpc.run, StudyConfig(out_dir=tmp_path, quick=True))
    assert result.passed, [c for c in result.checks if not c.passed]
    record = json.loads((tmp_path / "benchmarks" / "mpc.json").read_text())
    solves = {(r["plant"], r["solver"], r["warm_start"]): r for r in record["records"]}
    assert set(solves) == {("pendulum", "clarabel", False), ("pendulum", "osqp", True),
                           ("pendulum", "osqp", False), ("cart_pole_sdf", "clarabel", False)}
    rows = {(r["plant"], r["horizon"]): r for r in record["records"] if r["solver"] == "clarabel"}
    assert rows[("pendulum", 20)]["budget_s"] == 2e-3
    assert rows[("cart_pole_sdf", 30)]["budget_s"] == 5e-3
    # OSQP warm against cold, from the same initial states, in one table with their ratio
    warm = next(t for t in result.tables if t.title.startswith("OSQP with and without"))
    (line,) = warm.to_records()
    cold_s, warm_s = (solves["pendulum", "osqp", w]["solve_median_s"] for w in (False, True))
    assert line["plant"] == "pendulum" and line["cold / warm (wall)"] == \
        pytest.approx(cold_s / warm_s)
    assert all(r["iterations_median"] > 0 for r in solves.values())
    for r in record["records"]:
        samples = round(bench_mpc.QUICK_END_S / bench_mpc.SAMPLE_PERIOD)  # t = 0, dt, ...
        assert r["samples"] in (samples, samples + 1)  # the sample at the end: rounding
        assert 0 < r["solve_median_s"] <= r["solve_max_s"]
        assert r["ratio_to_budget"] == pytest.approx(r["solve_median_s"] / r["budget_s"])
        assert r["failures"] == 0 and r["inputs_in_box"]
    assert rows[("cart_pole_sdf", 30)]["path_slack_max"] >= 0.0
    assert ("bench_mpc", "studies.bench.mpc") in STUDIES
