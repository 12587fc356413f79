"""The study contract's helpers: tables, memory measurement, seeded streams, executor flags."""

import functools
import subprocess
import sys

import numpy as np
import pytest

import studies.harness.environment
from studies.harness.cli import study_main
from studies.harness.config import StudyConfig
from studies.harness.metadata import peak_rss_mb
from studies.harness.results import Table
from systems.executors import ExecutorOptions

PARENT_BALLAST_MB = 300
CHILD_CEILING_MB = 200  # a bare interpreter importing numpy is far below this


def test_markdown_escapes_pipes_inside_cells():
    text = Table("t", ["case", "value"], [["|w| <= 0.01", 1.5]]).to_markdown()
    assert "| \\|w\\| <= 0.01 | 1.5 |" in text


def test_peak_rss_of_a_child_is_its_own_not_its_parents():
    ballast = np.ones(PARENT_BALLAST_MB * 2**20 // 8)
    code = "from studies.harness.metadata import peak_rss_mb; print(peak_rss_mb())"
    child = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True)
    assert float(child.stdout) < CHILD_CEILING_MB
    assert peak_rss_mb() >= PARENT_BALLAST_MB
    del ballast


def test_seeded_streams_are_reproducible_and_independent():
    config = StudyConfig(seed=5)
    assert np.array_equal(config.rng(1).random(3), StudyConfig(seed=5).rng(1).random(3))
    assert not np.array_equal(config.rng(1).random(3), config.rng(2).random(3))


def _fake_run(config):
    raise AssertionError("nothing may run with bad executor options")


def test_a_study_command_line_refuses_bad_executor_flags(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        study_main("fake", "a fake study", _fake_run,
                   ["--executor", "local", "--scheduler", "tcp://host:8786",
                    "--out", str(tmp_path)])
    assert info.value.code == 2 and "needs kind 'dask'" in capsys.readouterr().err


def test_a_study_command_line_exits_2_when_the_scheduler_does_not_answer(tmp_path, capsys,
                                                                         monkeypatch):
    monkeypatch.setattr(studies.harness.environment, "ExecutorOptions",
                        functools.partial(ExecutorOptions, connect_timeout_s=1.0))
    code = study_main("fake", "a fake study", _fake_run,
                      ["--scheduler", "tcp://127.0.0.1:9", "--out", str(tmp_path)])
    assert code == 2 and "no Dask scheduler answered" in capsys.readouterr().err
