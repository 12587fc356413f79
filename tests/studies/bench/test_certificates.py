"""The certificates benchmark in quick mode: its records, and the checks it makes."""

import json

import pytest

from studies import STUDIES
from studies.bench import certificates as bench_certificates
from studies.harness.cli import run_study
from studies.harness.config import StudyConfig


@pytest.mark.slow
def test_quick_benchmark_certifies_the_pendulum_and_writes_its_record(tmp_path):
    result = run_study(bench_certificates.NAME, bench_certificates.run,
                       StudyConfig(out_dir=tmp_path, quick=True))
    assert result.passed, [c for c in result.checks if not c.passed]
    record = json.loads((tmp_path / "benchmarks" / "certificates.json").read_text())
    (row,) = record["rows"]  # quick mode: the pendulum's stage 1 only
    assert row["certified"] and row["rho"] > 0 < row["radius"]
    assert row["runs"] == bench_certificates.QUICK_REPEATS and row["median_s"] > 0
    assert row["budget_s"] == bench_certificates.STAGE1_BUDGET_S
    assert ("bench_certificates", "studies.bench.certificates") in STUDIES
