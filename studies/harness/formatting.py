"""How numbers and column headers are written in the studies' tables (Markdown, HTML, README).

Numbers (:func:`format_number`): ``SIGNIFICANT_FIGURES`` significant figures
(3 unless a table asks for more for a column), integers and integral floats as
integers, thousands separated by commas from 10,000, scientific notation below
1e-3 and from 1e15 (``2.26e-4``), the shortest exact form when fewer digits
already give the value (0.5, not 0.500), and never rounded onto +-1 when the
value is not +-1 (0.9996 stays 0.9996: a success rate or a ratio must not look
exact when it is not). NaN is "-". Booleans are "yes" / "no".

Headers (:func:`column_header`): the unit is written in brackets at the end,
``"solve [ms]"``, ``"peak RSS [MB]"``. A header written the older way, with its
unit as the last word (``"wall s"``, ``"peak RSS MB"``) or after an underscore
(``"build_s"``, ``"solve_ms"``), is shown in that form, so every study's
tables read alike; the records (summary.json) keep the names as written.

Text in Markdown (:func:`markdown_text`): every name, title, cell, caption and
note that reaches ``report.md`` is written as literal text, since names are
user input (a URDF robot's name, a plant's state names): ``&``, ``<``, ``>``
as HTML entities (no tag survives), the Markdown punctuation (backslash,
backtick, ``*``, ``_`` outside a word, brackets, ``|``, ``~``) backslash-escaped (no code,
emphasis, link or table cell boundary), line breaks and
other control characters as spaces (a row stays one row). Link targets
(:func:`markdown_link_target`) are percent-encoded. ``report.html`` escapes
with ``html.escape`` instead.
"""

from __future__ import annotations

import html
import math
import re
from urllib.parse import quote

import numpy as np

SIGNIFICANT_FIGURES = 3
THOUSANDS_FROM = 10_000
"""Integers from this magnitude get thousands separators (91,035)."""
SCIENTIFIC_BELOW = 1e-3
SCIENTIFIC_FROM = 1e15
MAX_DECIMALS = 15

UNITS = {"s": "s", "ms": "ms", "us": "us", "kB": "kB", "MB": "MB", "GB": "GB",
         "mb": "MB", "gb": "GB", "kb": "kB"}
"""Unit words recognised at the end of a header (the lower-case forms after an underscore)."""


def format_cell(value, significant: int = SIGNIFICANT_FIGURES) -> str:
    """A table cell: bools as yes/no, numbers by :func:`format_number`, anything else as str."""
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, int | np.integer):
        return _integer(int(value))
    if isinstance(value, float | np.floating):
        return format_number(float(value), significant)
    return "" if value is None else str(value)


def format_number(value: float, significant: int = SIGNIFICANT_FIGURES) -> str:
    """``value`` with ``significant`` significant figures (see the module docstring)."""
    if math.isnan(value):
        return "-"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if value == 0:
        return "0"
    magnitude = abs(value)
    if value == int(value) and magnitude < SCIENTIFIC_FROM:
        return _integer(int(value))
    if magnitude < SCIENTIFIC_BELOW or magnitude >= SCIENTIFIC_FROM:
        return _scientific(value, significant)
    exponent = math.floor(math.log10(magnitude))
    decimals = max(0, significant - 1 - exponent)
    if abs(float(f"{value:.{decimals}f}")) >= 10.0 ** (exponent + 1):  # 9.996 -> 10.0
        decimals = max(0, decimals - 1)
    while abs(float(f"{value:.{decimals}f}")) == 1.0 and decimals < MAX_DECIMALS:
        decimals += 1  # 0.9996 must not print as 1.00
    for shorter in range(decimals):
        if float(f"{value:.{shorter}f}") == value:
            decimals = shorter
            break
    return f"{value:,.{decimals}f}" if magnitude >= THOUSANDS_FROM else f"{value:.{decimals}f}"


def significant_digits(value: float) -> int:
    """How many significant digits ``repr(value)`` shows (230.8806 -> 7, 2.01 -> 3)."""
    if not math.isfinite(value) or value == 0:
        return 1
    mantissa = repr(abs(float(value))).split("e")[0].replace(".", "").lstrip("0")
    if value == int(value):
        mantissa = mantissa.rstrip("0") or "0"
    return max(1, len(mantissa))


def column_header(name: str) -> str:
    """``name`` with its unit in brackets at the end: ``"wall s"`` -> ``"wall [s]"``."""
    if name.endswith("]"):
        return name
    for separator in (" ", "_"):
        head, found, unit = name.rpartition(separator)
        if found and head.strip() and unit in UNITS and (separator == " " or unit.islower()):
            return f"{head.strip()} [{UNITS[unit]}]"
    return name


_MARKDOWN_PUNCTUATION = re.compile(r"([\\`*\[\]|~]|(?<![^\W_])_|_(?![^\W_]))")
"""Backslash, backtick, ``*``, brackets, ``|``, ``~``, and ``_`` unless inside a word (CommonMark
never reads an intraword underscore as emphasis: ``S_stage1`` stays as it is)."""
_CONTROL = re.compile(r"[\x00-\x1f\x7f\x85\u2028\u2029]+")


def markdown_text(value) -> str:
    """``value`` (any object, shown by ``str``) as literal inline Markdown text (module doc)."""
    text = _CONTROL.sub(" ", str(value))
    return _MARKDOWN_PUNCTUATION.sub(r"\\\1", html.escape(text, quote=False))


def markdown_link_target(target: str) -> str:
    """A relative path or URL as a Markdown link target: percent-encoded, ``/`` kept."""
    return quote(str(target), safe="/")


def markdown_table(title: str, headers: list[str], rows: list[list[str]], note: str = "") -> str:
    """A bold title, then a Markdown table of the already formatted ``rows``, every cell
    literal text (:func:`markdown_text`), then the note."""
    lines = [f"**{markdown_text(title)}**", "",
             "| " + " | ".join(markdown_text(h) for h in headers) + " |",
             "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(markdown_text(cell) for cell in row) + " |" for row in rows]
    if note:
        lines += ["", markdown_text(note)]
    return "\n".join(lines)


def _integer(value: int) -> str:
    return f"{value:,}" if abs(value) >= THOUSANDS_FROM else str(value)


def _scientific(value: float, significant: int) -> str:
    mantissa, exponent = f"{value:.{max(0, significant - 1)}e}".split("e")
    for shorter in range(significant - 1):
        candidate = f"{value:.{shorter}e}"
        if float(candidate) == value:
            mantissa = candidate.split("e")[0]
            break
    return f"{mantissa}e{int(exponent)}"
