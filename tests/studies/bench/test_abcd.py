"""The abstraction benchmark's cases past three dimensions and its records (quick sizes)."""



import pytest

from studies.bench import abcd
from studies.bench.abcd import SCOTS_REFERENCE, median_record
from studies.bench.abcd_tables import case_table, size_table, target_table
from studies.harness.abcd_case_run import run_case_in_subprocess
from studies.harness.config import StudyConfig
from studies.harness.results import MAX_COLUMNS
from systems.abcd.catalog import case_names


@pytest.mark.slow
def test_names_records_and_tables():
    assert "car_5d" not in case_names(False) and "car_5d" in case_names(False, beyond=True)
    assert "scots_vehicle_full_rk4" in case_names(False)
    runs = [run_case_in_subprocess("double_integrator_4d", True, _tmp(), cold=cold)
            for cold in (True, False)]
    record = median_record(runs)
    assert record["compile_cold_s"] == runs[0]["compile_s"] > record["compile_cached_s"]
    assert record["repeats"] == 2 and record["safety_numpy_s"] > 0
    tables = case_table([record], 2, True)
    assert all(len(t.columns) <= MAX_COLUMNS and t.columns[0] == "case" for t in tables)
    assert sum(len(t.columns) - 1 for t in tables) == 22  # every value of the one-table form
    table = next(t for t in tables if "kernel" in t.columns)
    assert table.rows[0][table.columns.index("kernel")] == "compiled"
    targets = target_table([record], True)
    assert any("safety" in row[0] for row in targets.rows)
    assert "cannot be built in CI" in SCOTS_REFERENCE["provenance"]
    sizes = record["controller_sizes"]
    assert sizes["compact_lookup_same"] and sizes["compact_bytes"] < sizes["list_bytes"]
    assert size_table([record], True).rows[0][0] == "double_integrator_4d"


def _tmp():
    import tempfile
    from pathlib import Path

    return Path(tempfile.mkdtemp(prefix="bench-abcd-"))


@pytest.mark.slow
def test_quick_mode_runs_each_case_once_with_warm_caches_and_keeps_its_checks(tmp_path,
                                                                               monkeypatch):
    """The main job runs the benchmark quick: one fresh process per case and no cold-cache
    process (that one recompiles every numba kernel); the full benchmark still measures the
    first compile in its first process. Every check that is not about timing stays."""
    calls = []

    def spy(name, quick, workdir, **kwargs):
        calls.append((name, kwargs["cold"]))
        return run_case_in_subprocess(name, quick, workdir, **kwargs)

    monkeypatch.setattr(abcd, "run_case_in_subprocess", spy)
    monkeypatch.setattr(abcd, "case_names", lambda quick, beyond: ["pendulum_w"])
    monkeypatch.setattr(abcd, "specification_case_names", lambda quick: ("unicycle_patrol",))
    result = abcd.run(StudyConfig(out_dir=tmp_path, quick=True))
    assert calls == [("pendulum_w", False)]
    names = [check.name for check in result.checks]
    assert names == ["pendulum_w: initial state wins",
                     "pendulum_w: verify_controller finds no violation",
                     "pendulum_w: the compact controller answers as the synthesized one",
                     "unicycle_patrol: verify_specification finds no run that breaks it",
                     "unicycle_patrol: the compact product controller answers as the "
                     "controller"]
    assert all(check.passed for check in result.checks)
    specs = next(t for t in result.tables if t.title.startswith("Specifications beyond"))
    row = dict(zip(specs.columns, specs.rows[0], strict=True))
    assert row["case"] == "unicycle_patrol" and row["winning initial cells"] > 0
    assert row["ratio"] == row["product synthesis s"] / row["plain reach-avoid s"]
    assert row["product controller kB"] > row["plain controller kB"]
    compact = next(t for t in result.tables if t.title.startswith("Specification controllers"))
    row = dict(zip(compact.columns, compact.rows[0], strict=True))
    assert row["compact bytes"] < row["product controller bytes"]
    timing = next(t for t in result.tables if t.title.endswith("time beside the paper and SCOTS"))
    assert timing.rows[0][timing.columns.index("compile s (cold cache)")] is None
    assert "median of 1 fresh processes" in result.tables[0].title
    assert abcd.cold_flags(False) == [True, False, False, False, False]
