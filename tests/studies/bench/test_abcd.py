"""The abstraction benchmark's cases past three dimensions and its records (quick sizes)."""



from studies.bench.abcd import SCOTS_REFERENCE, median_record
from studies.bench.abcd_tables import case_table, target_table
from studies.harness.abcd_case_run import run_case_in_subprocess
from studies.harness.results import MAX_COLUMNS
from systems.abcd.catalog import case_names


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


def _tmp():
    import tempfile
    from pathlib import Path

    return Path(tempfile.mkdtemp(prefix="bench-abcd-"))
