"""A study's result types: tables as Markdown."""

from studies.harness.results import Table


def test_markdown_escapes_pipes_inside_cells():
    text = Table("t", ["case", "value"], [["|w| <= 0.01", 1.5]]).to_markdown()
    assert "| \\|w\\| &lt;= 0.01 | 1.5 |" in text  # | escaped, < as an entity: renders as typed
