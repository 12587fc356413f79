"""A study's result types: tables as Markdown."""

import json

import pytest

from studies.harness.cli import SUMMARY_CHECK, run_study
from studies.harness.config import StudyConfig
from studies.harness.results import (
    MAX_COLUMNS,
    SplitTable,
    StudyResult,
    Table,
    merge_records,
    split_table,
)
from systems.errors import ParameterError


def test_markdown_escapes_pipes_inside_cells():
    text = Table("t", ["case", "value"], [["|w| <= 0.01", 1.5]]).to_markdown()
    assert "| \\|w\\| &lt;= 0.01 | 1.5 |" in text  # | escaped, < as an entity: renders as typed


def test_a_table_wider_than_a_page_is_refused_by_name():
    Table("fits", [f"c{k}" for k in range(MAX_COLUMNS)], [])
    with pytest.raises(ParameterError, match=rf"'too wide' has {MAX_COLUMNS + 1} columns.*"
                                             rf"MAX_COLUMNS = {MAX_COLUMNS}"):
        Table("too wide", [f"c{k}" for k in range(MAX_COLUMNS + 1)], [])


def test_split_table_keeps_every_value_and_merge_records_rejoins_them():
    columns = ["case", "a", "b", "c", "d"]
    rows = [["x", 1, 2, 3, 4], ["y", 5, 6, 7, 8]]
    parts = split_table("wide", columns, rows, ["case"], [("first", ["a", "c"]),
                                                          ("second", ["b", "d"])], note="n",
                        significant={"b": 5})
    assert [t.title for t in parts] == ["wide: first", "wide: second"]
    assert [t.columns for t in parts] == [["case", "a", "c"], ["case", "b", "d"]]
    assert [t.note for t in parts] == ["n", ""] and parts[1].significant == {"b": 5}
    assert merge_records(parts) == [dict(zip(columns, row, strict=True)) for row in rows]
    for keys, split in ((["case"], [("p", ["a", "b", "c"])]),  # d dropped
                        (["case"], [("p", ["a", "b", "c", "d", "e"])]),  # e unknown
                        (["case", "a"], [("p", ["a", "b", "c", "d"])])):  # a twice
        with pytest.raises(ParameterError, match="split of table 'wide'"):
            split_table("wide", columns, rows, keys, split)
    gathered = SplitTable("wide", columns, ["case"], [("all", columns[1:])])
    gathered.rows += rows
    assert gathered.tables()[0].rows == rows
    with pytest.raises(ParameterError, match="split of table 'wide'"):
        SplitTable("wide", columns, ["case"], [("p", ["a"])])


def _summarized(config):
    result = StudyResult("s", "S", summary="What the section shows.")
    result.check("ran", True)
    return result


def _bare(config):
    result = StudyResult("s", "S")
    result.check("ran", True)
    return result


def test_summary_json_carries_the_summary_and_a_study_without_one_fails(tmp_path):
    result = run_study("s", _summarized, StudyConfig(out_dir=tmp_path))
    assert result.passed
    summary = json.loads((tmp_path / "s" / "summary.json").read_text())
    assert summary["summary"] == "What the section shows."
    bare = run_study("s", _bare, StudyConfig(out_dir=tmp_path))
    assert not bare.passed and [c.name for c in bare.checks if not c.passed] == [SUMMARY_CHECK]
