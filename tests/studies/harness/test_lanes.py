"""The main job's second lane: studies in a child process, stopped with it, a crash reported."""

import os
import signal
import threading
import time

import pytest

from studies.harness.config import StudyConfig
from studies.harness.lanes import (
    HAND_OUT_ORDER,
    LaneStopped,
    StudyLane,
    default_lanes,
    hand_out_order,
    run_in_lanes,
    run_one,
)

SHORT = {"bench_certificates": "studies.bench.certificates", "bench_plants": "studies.bench.plants"}
LONG = ("chapter3", "studies.chapter3.study")


def _config(tmp_path) -> StudyConfig:
    return StudyConfig(out_dir=tmp_path, seed=3, quick=True, progress=None)


def _gone(pid: int, within: float = 10.0) -> bool:
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.05)
    return False


def test_longest_first_then_the_rest_in_their_order():
    names = ["chapter2", "bench_mpc", "compare", "extra", "chapter3"]
    assert hand_out_order(names) == ["compare", "chapter3", "chapter2", "bench_mpc", "extra"]
    assert set(HAND_OUT_ORDER) == {"compare", "chapter3", "chapter4", "beyond", "chapter2"}


def test_one_lane_under_dask():
    assert default_lanes("dask") == 1
    assert default_lanes("local") == min(2, os.cpu_count() or 1)


@pytest.mark.slow
def test_two_lanes_run_every_study_once_and_one_in_the_child(tmp_path):
    here, results = [], []

    def run_here(name, module, config):
        here.append(name)
        return run_one(name, module, config)

    lane = StudyLane()
    try:
        run_in_lanes(SHORT, _config(tmp_path), lane, lambda: None, results.append, run_here)
    finally:
        lane.close()
    assert sorted(r.name for r in results) == sorted(SHORT)
    assert all(r.passed for r in results)
    assert len(here) == 1  # the other one ran in the lane's child
    assert all((tmp_path / name / "summary.json").is_file() for name in SHORT)
    assert _gone(lane._process.pid)


@pytest.mark.slow
def test_stop_ends_the_study_and_its_process_group(tmp_path):
    lane = StudyLane()
    pid = lane._process.pid
    threading.Timer(3.0, lane.stop).start()
    with pytest.raises(LaneStopped):
        lane.run(*LONG, _config(tmp_path))
    assert _gone(pid)
    with pytest.raises(ProcessLookupError):
        os.killpg(pid, 0)  # nothing of its session is left (its Monte-Carlo pool neither)


@pytest.mark.slow
def test_a_dead_lane_fails_its_study_not_the_run(tmp_path):
    lane = StudyLane()
    threading.Timer(3.0, os.kill, (lane._process.pid, signal.SIGKILL)).start()
    result = lane.run(*LONG, _config(tmp_path))
    lane.stop()
    assert not result.passed
    assert "exit code -9" in result.checks[-1].detail
