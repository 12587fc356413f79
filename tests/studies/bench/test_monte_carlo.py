"""The Monte-Carlo benchmark in quick mode: every backend, the executor in each record."""

import json

import pytest

from studies.bench import monte_carlo as bench_monte_carlo
from studies.harness.cli import run_study
from studies.harness.config import StudyConfig

pytestmark = pytest.mark.timeout(600)  # a hang guard: a regression fails, CI does not stall


# The benchmark measures the start-up of every start method, "fork" too, on purpose
@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:This process .* is multi-threaded:DeprecationWarning")
def test_quick_benchmark_records_each_backend_and_its_executor(tmp_path, monkeypatch):
    monkeypatch.setattr(bench_monte_carlo, "REPEATS", 1)  # correctness here, not speed
    monkeypatch.setattr(bench_monte_carlo, "QUICK_RUNS", bench_monte_carlo.QUICK_TASK_SAMPLES)
    result = run_study(bench_monte_carlo.NAME, bench_monte_carlo.run,
                       StudyConfig(out_dir=tmp_path, seed=3, quick=True))
    assert result.passed, [c for c in result.checks if not c.passed]
    record = json.loads((tmp_path / "benchmarks" / "monte_carlo.json").read_text())
    assert record["identical_for_2_workers_1_worker_in_process_and_dask"] is True
    backends = [record, record["single_worker"], record["in_process"],
               record["dask_local_cluster"]]
    assert [e["executor"] for e in backends] == ["local", "local", "local", "dask"]
    assert record["dask_local_cluster"]["workers"] == bench_monte_carlo.DASK_WORKERS
    assert record["dask_local_cluster"]["cluster_startup_s"] > 0
    overheads = record["overhead_per_task"]
    assert [(o["executor"], o["workers"]) for o in overheads] == \
        [("local", 1), ("local", 2), ("dask", 2)]
    assert all(o["identical"] and o["samples"] == bench_monte_carlo.QUICK_TASK_SAMPLES
               for o in overheads)
