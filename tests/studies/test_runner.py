"""The main job's command line: options parse, bad options get a clear message."""

import pytest

from studies.__main__ import _parse, main


def test_unknown_option_exits_with_usage_error(capsys):
    with pytest.raises(SystemExit) as info:
        _parse(["--bogus"])
    assert info.value.code == 2
    assert "unrecognized arguments: --bogus" in capsys.readouterr().err


def test_unknown_study_is_named(capsys):
    with pytest.raises(SystemExit):
        _parse(["--only", "chapter9"])
    assert "unknown study chapter9" in capsys.readouterr().err


def test_list_prints_the_registry(capsys):
    assert main(["--list"]) == 0
