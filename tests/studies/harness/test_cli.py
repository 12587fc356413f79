"""A study's command line: bad executor flags and an unreachable scheduler exit 2."""

import errno
import functools

import pytest

import studies.harness.environment
from studies.harness.cli import run_study, study_main
from studies.harness.config import StudyConfig
from studies.harness.files import WRITE_FAILED_EXIT, ResultsWriteError
from systems.executors import ExecutorOptions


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


def _full_disk(config):
    raise OSError(errno.ENOSPC, "No space left on device")


def test_a_study_that_cannot_write_exits_3_not_1(tmp_path, capsys):
    with pytest.raises(ResultsWriteError, match="No space left on device"):
        run_study("fake", _full_disk, StudyConfig(out_dir=tmp_path))
    code = study_main("fake", "a fake study", _full_disk, ["--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == WRITE_FAILED_EXIT == 3
    assert [line for line in err.splitlines() if line.startswith("error:")] == [
        f"error: could not write the results: a file under {tmp_path}: No space left on device"]
    assert "Traceback" not in err
