"""The plants benchmark in quick mode: its records, and the checks it makes."""

import json

import pytest

from studies import STUDIES
from studies.bench import plants as bench_plants
from studies.harness.cli import run_study
from studies.harness.config import StudyConfig


@pytest.mark.slow
def test_quick_benchmark_writes_records_and_passes_its_checks(tmp_path):
    result = run_study(bench_plants.NAME, bench_plants.run,
                       StudyConfig(out_dir=tmp_path, quick=True))
    assert result.passed, [c for c in result.checks if not c.passed]
    record = json.loads((tmp_path / "benchmarks" / "plants.json").read_text())
    evaluator = {r["plant"]: r for r in record["evaluator"]}
    assert {"pendulum", "nonlinear3d", "unicycle", "scots_vehicle"} <= set(evaluator)
    for r in evaluator.values():
        assert r["points"] == bench_plants.QUICK_POINTS and r["hand_s"] > 0 < r["compiled_s"]
        assert r["max_relative_difference"] <= bench_plants.AGREEMENT
    assert all(r["max_relative_excess"] <= 0.1 for r in record["hand_vs_derived"])
    assert all(r["sound_splits1"] and r["sound_splits4"] for r in record["derived_vs_sampled"])
    assert all(r["ratio_splits4"] <= r["ratio_splits1"] * (1 + 1e-9)
               for r in record["derived_vs_sampled"])
    assert ("bench_plants", "studies.bench.plants") in STUDIES
