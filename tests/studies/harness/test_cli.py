"""A study's command line: bad executor flags, an unreachable scheduler, an empty --out: exit 2;
results that cannot be written: exit 3."""

import argparse
import errno
import functools

import pytest

import studies.harness.environment
from studies.harness.cli import add_common_arguments, run_study, study_main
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


@pytest.mark.parametrize("out", ["", "   "])
def test_an_empty_out_directory_is_refused_with_exit_2(out, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # what an empty --out used to write into
    with pytest.raises(SystemExit) as info:
        study_main("fake", "a fake study", _fake_run, ["--out", out])
    assert info.value.code == 2
    assert "--out: must name a directory" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_the_common_arguments_of_the_main_job_refuse_an_empty_out_too(capsys):
    # python -m studies parses --out with add_common_arguments, before any study runs
    parser = argparse.ArgumentParser(prog="python -m studies")
    add_common_arguments(parser)
    with pytest.raises(SystemExit) as info:
        parser.parse_args(["--out", ""])
    assert info.value.code == 2 and "must name a directory" in capsys.readouterr().err
    assert str(parser.parse_args(["--out", "."]).out) == "."
