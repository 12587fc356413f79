"""A study's result: its summary, tables, figures, animations, checks, notes and headline rows.

Tables format their numbers and headers through studies/harness/formatting.py. A table has
at most ``MAX_COLUMNS`` columns (what a Markdown or PDF page holds); a wider one is refused
at construction, and :func:`split_table` splits one set of rows into tables that share their
key columns.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

from studies.harness.formatting import (
    SIGNIFICANT_FIGURES,
    column_header,
    format_cell,
    markdown_table,
)
from systems.errors import ParameterError

MAX_COLUMNS = 10
"""The most columns a table may have: a wider one does not fit a page of the report."""


@dataclass
class Table:
    """A result table; ``rows`` hold numbers or strings, formatted on output.

    Numbers are written with ``SIGNIFICANT_FIGURES`` (3) significant figures,
    or ``significant[column]`` for a column that needs more (e.g. a value set
    beside a paper's 4-decimal one); headers carry their unit in brackets,
    ``"solve [ms]"``, and a header with its unit as the last word ("wall s")
    is shown that way (studies/harness/formatting.py). ``to_records`` keeps the raw
    values and the column names as written.
    """

    title: str
    columns: list[str]
    rows: list[list]
    note: str = ""
    significant: dict[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if len(self.columns) > MAX_COLUMNS:
            raise ParameterError(
                f"table {self.title!r} has {len(self.columns)} columns, more than MAX_COLUMNS = "
                f"{MAX_COLUMNS} (a page's width); split it into tables that belong apart "
                "(studies.harness.results.split_table)")

    def headers(self) -> list[str]:
        """The column names as shown, with their units in brackets."""
        return [column_header(c) for c in self.columns]

    def formatted_rows(self) -> list[list[str]]:
        """Every cell as shown in the report."""
        figures = [self.significant.get(c, SIGNIFICANT_FIGURES) for c in self.columns]
        return [[format_cell(v, figures[k] if k < len(figures) else SIGNIFICANT_FIGURES)
                 for k, v in enumerate(row)] for row in self.rows]

    def to_markdown(self) -> str:
        """The table in Markdown, every title, header, cell and note as literal text."""
        return markdown_table(self.title, self.headers(), self.formatted_rows(), self.note)

    def to_records(self) -> list[dict]:
        return [dict(zip(self.columns, row, strict=True)) for row in self.rows]


@dataclass
class Check:
    """A study's own acceptance check; a failed one fails the run."""

    name: str
    passed: bool
    detail: str = ""


@dataclass
class StudyResult:
    name: str
    title: str
    summary: str = ""
    """What the study's section shows (the experiment, the plants, what is measured and how it
    is judged), the first paragraph of its section; prose only, never a measured figure."""
    tables: list[Table] = field(default_factory=list)
    figures: list[tuple[Path, str]] = field(default_factory=list)  # (path, caption)
    animations: list = field(default_factory=list)
    """``diagrams.animation.Animation`` records (path, caption, frames): Meshcat replays of
    the study's closed loops, linked (not embedded) by the report."""
    checks: list[Check] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    elapsed_s: float = float("nan")
    headline: list[list] = field(default_factory=list)
    """Rows [experiment, quantity, paper, ours, ours/paper] for the README's results table."""

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)

    def compare(self, experiment: str, quantity: str, paper, ours) -> None:
        """Add a headline row setting the paper's value beside ours (ratio if both numeric)."""
        ratio = float("nan")
        if isinstance(paper, int | float) and isinstance(ours, int | float) and paper:
            ratio = float(ours) / float(paper)
        self.headline.append([experiment, quantity, paper, ours, ratio])

    def check(self, name: str, passed: bool, detail: str = "") -> bool:
        self.checks.append(Check(name, bool(passed), detail))
        if not passed:
            logging.getLogger(f"studies.{self.name}").error("check failed: %s %s", name, detail)
        return bool(passed)


def split_table(title: str, columns: list[str], rows: list[list], keys: list[str],
                parts: list[tuple[str, list[str]]], note: str = "",
                significant: dict[str, int] | None = None) -> list[Table]:
    """One table per ``(suffix, columns)`` of ``parts``, titled ``f"{title}: {suffix}"``, each
    with the ``keys`` columns first and then its own; every column of ``columns`` is in
    ``keys`` or in exactly one part (nothing dropped, nothing twice, else ParameterError).
    ``note`` goes to the first table; ``significant`` to each that has the column."""
    named = list(keys) + [c for _, part in parts for c in part]
    if sorted(named) != sorted(columns) or len(set(named)) != len(named):
        raise ParameterError(
            f"split of table {title!r}: keys and parts must name each of its columns exactly "
            f"once; missing {sorted(set(columns) - set(named))}, unknown "
            f"{sorted(set(named) - set(columns))}, repeated "
            f"{sorted({c for c in named if named.count(c) > 1})}")
    index = {c: k for k, c in enumerate(columns)}
    tables = []
    for number, (suffix, part) in enumerate(parts):
        chosen = list(keys) + list(part)
        tables.append(Table(f"{title}: {suffix}", chosen,
                            [[row[index[c]] for c in chosen] for row in rows],
                            note if number == 0 else "",
                            {c: f for c, f in (significant or {}).items() if c in chosen}))
    return tables


def merge_records(tables: list[Table]) -> list[dict]:
    """The records of tables made by one :func:`split_table`, row by row in one dict each:
    the records the one wide table would have had (ParameterError if their rows differ)."""
    records = [table.to_records() for table in tables]
    if len({len(r) for r in records}) > 1:
        raise ParameterError(f"merge_records: tables {[t.title for t in tables]} have "
                             f"{[len(r) for r in records]} rows; pass the parts of one split")
    return [{k: v for part in row for k, v in part.items()} for row in zip(*records, strict=True)]


@dataclass
class SplitTable:
    """Rows gathered under one set of ``columns`` wider than a page, shown as the tables of
    :func:`split_table` (``tables()``); a study appends to ``rows`` as it goes. The split is
    checked at construction (ParameterError)."""

    title: str
    columns: list[str]
    keys: list[str]
    parts: list[tuple[str, list[str]]]
    rows: list[list] = field(default_factory=list)
    note: str = ""

    def __post_init__(self) -> None:
        split_table(self.title, self.columns, [], self.keys, self.parts)

    def tables(self) -> list[Table]:
        return split_table(self.title, self.columns, self.rows, self.keys, self.parts, self.note)
