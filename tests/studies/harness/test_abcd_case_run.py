"""One ABCD case timed and verified: the cases past three dimensions in this process, and a
case in a child process that joins a Dask cluster (quick sizes)."""

import json

import pytest

from studies.harness.abcd_case_run import run_case, run_case_in_subprocess
from systems.abcd.abstraction import AUTO_COMPILED_PAIRS


@pytest.mark.parametrize("name, dimension", [("double_integrator_4d", 4), ("cartpole_4d", 4),
                                             ("car_5d", 5)])
@pytest.mark.slow
def test_cases_past_three_dimensions_run_on_the_compiled_path_and_verify(name, dimension):
    record = run_case(name, True, seed=5)
    json.dumps(record)  # plain data, as abcd.json stores it
    small = record["cells"] * record["inputs"] < AUTO_COMPILED_PAIRS  # auto: numpy below
    assert record["dimension"] == dimension and record["kernel"] == ("numpy" if small
                                                                      else "compiled")
    assert record["inputs"] == 25 or name == "cartpole_4d"
    # 4 n bytes per (cell, input), and the cell's int32 index shared by its inputs
    assert record["bytes_per_pair"] == pytest.approx(4 * dimension + 4 / record["inputs"])
    assert record["winning_cells"] >= record["target_cells"] > 0
    assert record["verification"]["violations"] == 0
    if name != "car_5d":  # at quick sizes only the car's target cells win (nothing to verify)
        assert record["winning_cells"] > record["target_cells"]
        assert record["verification"]["samples"] > 0
    assert 0 < record["estimated_mb"] and record["compile_s"] >= 0
    if name == "double_integrator_4d":
        assert record["safety_compiled_winning"] == record["safety_numpy_winning"] > 0


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_a_case_in_a_child_process_joins_a_dask_cluster_and_gives_the_local_result(tmp_path):
    """chapter 4 and bench_abcd run each case in a child process: with --executor dask the
    child joins the cluster at its scheduler address and sends its chunks of cells there."""
    distributed = pytest.importorskip("distributed")
    local = run_case_in_subprocess("pendulum_w", True, tmp_path / "local", seed=3)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        remote = run_case_in_subprocess("pendulum_w", True, tmp_path / "dask", seed=3,
                                        scheduler=cluster.scheduler_address)
    assert (local["executor"], remote["executor"]) == ("local", "dask")
    for key in ("cells", "inputs", "transitions", "winning_cells", "winning_cells_scots"):
        assert remote[key] == local[key], key
