"""The two-layer case runner on the reduced ``car_5d_lane``: the record the benchmark reads, the
initial state winning, the independent verification and the disturbed Drake closed loops."""

import pytest

from studies.harness.two_layer_case_run import main, run_two_layer_case


@pytest.mark.slow
def test_the_reduced_lane_case_wins_verifies_and_closes_in_drake():
    record = run_two_layer_case("car_5d_lane", quick=True, seed=3)
    assert record["initial_winning"] and record["initial_value"] > 0
    assert record["verification"]["samples"] > 0
    assert record["verification"]["violations"] == 0, record["verification"]["summary"]
    for kind in ("uniform", "vertex"):
        loops = record["closed_loops"][kind]
        assert loops["runs"] >= 1 and loops["sampled_guarantee_met"] == loops["runs"]
        assert loops["success_rate"] == 1.0 and loops["steps_in_avoid"] == 0
    layers = record["two_layer"]
    assert layers["fine_domain_cells"] < layers["fine_grid_cells"]
    assert record["cells"] == layers["coarse_cells"] + layers["fine_domain_cells"]


def test_an_unknown_case_is_refused(tmp_path):
    with pytest.raises(SystemExit):
        main(["--case", "segway", "--record", str(tmp_path / "r.json")])
