"""The trajectory-optimization benchmark in quick mode writes its records."""

import json

from studies import bench_trajopt
from studies.common import StudyConfig, run_study

REQUIRED = {"problem", "method", "N", "D", "build_s", "solve_s", "iterations", "t_f", "cost",
            "replay_error", "success"}


def test_quick_benchmark_writes_records(tmp_path):
    result = run_study(bench_trajopt.NAME, bench_trajopt.run,
                       StudyConfig(out_dir=tmp_path, quick=True))
    assert result.passed
    records = json.loads((tmp_path / "benchmarks" / "trajopt.json").read_text())
    assert isinstance(records, list)
    assert len(records) == 6
    for record in records:
        assert REQUIRED <= set(record)
        assert record["success"] and len(record["solve_runs_s"]) >= 5
        assert record["iterations"] > 0
