"""Numbers and headers in the tables: significant figures, integers, units in brackets; names in
Markdown as literal text."""

import re

import numpy as np
import pytest

from studies.harness.formatting import (
    column_header,
    format_cell,
    format_number,
    markdown_link_target,
    markdown_table,
    markdown_text,
    significant_digits,
)
from studies.harness.results import Table


@pytest.mark.parametrize("value, text", [
    (0.0223473, "0.0223"),  # the raw floats the issue quotes
    (0.00225861, "0.00226"),
    (230.8806, "231"),
    (8744.96, "8745"),
    (12744.96, "12,745"),
    (1.26222, "1.26"),
    (9.996, "10.0"),
    (0.5, "0.5"),  # exact with fewer digits: no padding zeros
    (12.5, "12.5"),
    (1000.0, "1000"),  # integral floats as integers
    (123456.7, "123,457"),
    (2.5e-4, "2.5e-4"),
    (0.0009996, "1.00e-3"),
    (1e20, "1e20"),
    (0.0, "0"),
    (-0.0031416, "-0.00314"),
    (float("nan"), "-"),
    (float("inf"), "inf"),
])
def test_numbers_get_three_significant_figures(value, text):
    assert format_number(value) == text


@pytest.mark.parametrize("value", [0.9996, 0.999998, 1.0004, -0.9999])
def test_a_value_near_one_is_never_shown_as_exactly_one(value):
    text = format_number(value)
    assert float(text) != pytest.approx(1.0, abs=0) and abs(float(text)) != 1.0
    assert abs(float(text) - value) <= 5e-4 * abs(value)


def test_cells_by_type():
    assert format_cell(True) == "yes" and format_cell(np.bool_(False)) == "no"
    assert format_cell(91035) == "91,035" and format_cell(np.int64(200)) == "200"
    assert format_cell(230.8806, 7) == "230.8806" and format_cell("1000/1000") == "1000/1000"
    assert format_cell(None) == ""


@pytest.mark.parametrize("name, shown", [
    ("wall s", "wall [s]"), ("peak RSS MB", "peak RSS [MB]"), ("build_s", "build [s]"),
    ("solve_ms", "solve [ms]"), ("stage-2 Riccati s", "stage-2 Riccati [s]"),
    ("solve [ms]", "solve [ms]"), ("runs", "runs"), ("ms/run", "ms/run"), ("t_f", "t_f"),
    ("s", "s"), ("status", "status"),
])
def test_headers_carry_their_unit_in_brackets(name, shown):
    assert column_header(name) == shown


def test_significant_digits_of_a_printed_value():
    assert [significant_digits(v) for v in (230.8806, 2.01, 8744.96, 1000.0)] == [7, 3, 6, 1]


def test_a_table_formats_every_cell_and_keeps_the_records_raw():
    table = Table("t", ["case", "solve_s", "paper"], [["a", 0.0223473, 230.8806]],
                  significant={"paper": 7})
    assert "| case | solve \\[s\\] | paper |" in table.to_markdown()  # [ ] escaped, rendered as is
    assert "| a | 0.0223 | 230.8806 |" in table.to_markdown()
    assert table.to_records() == [{"case": "a", "solve_s": 0.0223473, "paper": 230.8806}]


HOSTILE_NAMES = ["<script>alert(1)</script>", "a|b", "line\nbreak", "x](y",
                 "<img src=x onerror=alert(1)>", "*bold* _it_ `code` ~~s~~ [l]: u", "back\\|slash"]


def unescaped_pipes(line: str) -> int:
    """The "|" of a Markdown line that are not backslash-escaped (cell boundaries)."""
    return len(re.findall(r"(?<!\\)(?:\\\\)*\|", line))


@pytest.mark.parametrize("name", HOSTILE_NAMES)
def test_markdown_text_is_literal(name):
    text = markdown_text(name)
    assert "<" not in text and ">" not in text and "\n" not in text
    assert unescaped_pipes(text) == 0
    assert not re.search(r"(?<!\\)(?:\\\\)*[\[\]`*~]", text)  # no unescaped markup
    assert markdown_text("S_stage1 x86_64") == "S_stage1 x86_64"  # intraword "_" stays


def test_a_markdown_table_of_hostile_names_keeps_its_columns():
    table = markdown_table("<script>alert(1)</script>", ["name", "a|b", "line\nbreak"],
                           [[name, "1", name] for name in HOSTILE_NAMES], note="x](y")
    lines = table.splitlines()
    rows = [line for line in lines if line.startswith("|")]
    assert len(rows) == 2 + len(HOSTILE_NAMES)
    assert all(unescaped_pipes(row) == 4 for row in rows)
    assert "<" not in table and "](" not in table.replace("\\](", "")
    assert markdown_link_target("demo/fig (1)].png") == "demo/fig%20%281%29%5D.png"
