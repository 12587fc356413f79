"""The report of a main-job run: Markdown and self-contained HTML (figures embedded).

Each report file is written whole or not at all (studies/harness/files.py: a failed write
raises ResultsWriteError and leaves no partial file). Animations (Meshcat replays, megabytes
each) are linked, not embedded: the links
are relative to the run directory, beside which they were written.

Numbers follow studies/harness/formatting.py. In the headline table (the paper beside
ours) the paper's value is written as the paper printed it (up to
``HEADLINE_MAX_FIGURES`` significant figures); where ours agrees with it to
``AGREEMENT`` (a reproduced number, e.g. S = 230.8806) ours gets as many
significant figures as the paper's, elsewhere 3 (2.01 s beside 0.0223 s);
the ratio has 3, more only where it would otherwise read as exactly 1.
"""

from __future__ import annotations

import base64
import html
from pathlib import Path

from studies.harness.files import write_atomic
from studies.harness.formatting import (
    SIGNIFICANT_FIGURES,
    format_cell,
    markdown_link_target,
    markdown_text,
    significant_digits,
)
from studies.harness.results import StudyResult, Table

README_BEGIN = ("<!-- results:begin (written by `python -m studies --update-readme` from a "
                "complete full run) -->")
README_END = "<!-- results:end -->"
ANIMATIONS_INTRO = ("Animations: Meshcat replays of the closed loops (standalone HTML files that "
                    "play offline in a browser; drag to turn the view, Animations menu to pause "
                    "or scrub):")
HEADLINE_COLUMNS = ["experiment", "quantity", "paper", "ours", "ours / paper"]
HEADLINE_MAX_FIGURES = 7
AGREEMENT = 0.01
"""Relative difference below which ours is shown with the paper's precision."""


def headline_table(results: list[StudyResult]) -> Table:
    """Every study's paper-vs-ours rows in one table, their numbers formatted (module doc)."""
    rows = [_headline_row(row) for result in results for row in result.headline]
    return Table("The paper beside ours", HEADLINE_COLUMNS, rows)


def _headline_row(row: list) -> list:
    experiment, quantity, paper, ours, ratio = row
    figures = SIGNIFICANT_FIGURES
    if _is_number(paper):
        printed = float(f"{float(paper):.{HEADLINE_MAX_FIGURES}g}")  # 4.6499999999999995: 4.65
        if _is_number(ours) and abs(float(ours) - printed) <= AGREEMENT * abs(printed):
            figures = max(significant_digits(printed), SIGNIFICANT_FIGURES)
        paper = format_cell(printed, HEADLINE_MAX_FIGURES)
    if _is_number(ours):
        ours = format_cell(float(ours), figures)
    return [experiment, quantity, paper, ours, ratio]


def _is_number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def update_readme(readme: Path, results: list[StudyResult], metadata: dict) -> bool:
    """Write the results page beside the README (``RESULTS_PAGE``: the run, the paper beside
    ours, each study's tables and checks) and replace the README's results block with a short
    headline (:func:`readme_headline`); False, and nothing written, if the README has no block."""
    text = readme.read_text()
    if README_BEGIN not in text or README_END not in text:
        return False
    head, rest = text.split(README_BEGIN, 1)
    _, tail = rest.split(README_END, 1)
    page = readme.parent / RESULTS_PAGE
    page.parent.mkdir(parents=True, exist_ok=True)
    page.write_text(results_page(results, metadata))
    block = "\n".join([README_BEGIN, "", *readme_headline(results, metadata), "", README_END])
    readme.write_text(head + block + tail)
    return True


RESULTS_PAGE = Path("docs") / "results.md"
"""The generated results page, relative to the README's directory."""
RESULTS_PAGE_NOTE = ("<!-- written by `python -m studies --update-readme` from a complete full "
                     "run of every study; do not edit by hand -->")


def run_line(metadata: dict) -> str:
    """Which run the generated results come from: date, seed, machine, versions, total time."""
    versions = ", ".join(f"{k} {v}" for k, v in metadata["versions"].items())
    return (f"From the full run of {metadata['date_utc']} (seed {metadata['seed']}, "
            f"{metadata['machine']['cpus']} CPUs, {versions}; total {metadata['total_s']:.0f} s)")


def lead_headline_table(results: list[StudyResult]) -> Table:
    """The first paper-vs-ours row of each study that has one, formatted as the full table."""
    rows = [_headline_row(result.headline[0]) for result in results if result.headline]
    return Table("The lead value of each study beside the paper's", HEADLINE_COLUMNS, rows)


def readme_headline(results: list[StudyResult], metadata: dict) -> list[str]:
    """The README's results block: the run, each study's lead row, where the rest is."""
    total = sum(len(result.headline) for result in results)
    link = RESULTS_PAGE.as_posix()
    return [
        f"{run_line(metadata)}, in which every study passed its checks:",
        "", lead_headline_table(results).to_markdown(), "",
        f"All {total} values set beside the paper's, and every study's tables and checks, are "
        f"in [{link}]({link}); the run's full report, with figures, is "
        "`results/latest/report.md`.",
    ]


def results_page(results: list[StudyResult], metadata: dict) -> str:
    """The generated results page: the run, the paper beside ours, then each study's summary,
    tables, notes and checks (its figures and animations stay in the run directory's report)."""
    lines = results_page_head(results, metadata)
    for result in results:
        passed = sum(check.passed for check in result.checks)
        lines += ["", f"## {result.title}", "", markdown_text(result.summary), "",
                  f"Study `{result.name}`: {passed}/{len(result.checks)} checks passed, "
                  f"{result.elapsed_s:.1f} s."]
        for note in result.notes:
            lines += ["", note]
        for table in result.tables:
            lines += ["", table.to_markdown()]
        if result.checks:
            lines += ["", "Checks:", ""]
            lines += [f"- [{'x' if c.passed else ' '}] {c.name}: {c.detail}" for c in result.checks]
    return "\n".join(lines) + "\n"


def results_page_head(results: list[StudyResult], metadata: dict) -> list[str]:
    """The results page up to the studies' sections: title, the run, the paper beside ours."""
    return ["# Results", "", RESULTS_PAGE_NOTE, "", f"{run_line(metadata)}.", "",
            headline_table(results).to_markdown()]


def _relative(path: Path, root: Path) -> str:
    try:
        return str(Path(path).resolve().relative_to(root.resolve()))
    except ValueError:
        return str(path)


def write_markdown(results: list[StudyResult], metadata: dict, out_dir: Path) -> Path:
    """``report.md``: the run, the paper beside ours, then per study its summary (what the
    section shows), status, notes, tables, checks, figures and animations; every name, cell,
    title, caption and note is literal text (studies/harness/formatting.py
    :func:`markdown_text`: no raw tag, no broken table or link)."""
    text, target = markdown_text, markdown_link_target
    lines = ["# Results", ""]
    lines += [f"- {text(line[2:])}" for line in _metadata_lines(results, metadata)]
    lines += ["", headline_table(results).to_markdown()]
    for result in results:
        lines += ["", f"## {text(result.title)}", "", text(result.summary), ""]
        lines.append(f"Status: **{'passed' if result.passed else 'FAILED'}**, "
                     f"{result.elapsed_s:.1f} s.")
        for note in result.notes:
            lines += ["", text(note)]
        for table in result.tables:
            lines += ["", table.to_markdown()]
        if result.checks:
            lines += ["", "Checks:", ""]
            lines += [f"- [{'x' if c.passed else ' '}] {text(c.name)}: {text(c.detail)}"
                      for c in result.checks]
        for path, caption in result.figures:
            lines += ["", f"![{text(caption)}]({target(_relative(path, out_dir))})", "",
                      f"*{text(caption)}*"]
        if result.animations:
            lines += ["", ANIMATIONS_INTRO, ""]
            lines += [f"- [{text(a.caption)}]({target(_relative(a.path, out_dir))}) "
                      f"({text(a.describe())})" for a in result.animations]
    return write_atomic(out_dir / "report.md", "\n".join(lines) + "\n")


def _metadata_lines(results: list[StudyResult], metadata: dict) -> list[str]:
    versions = ", ".join(f"{k} {v}" for k, v in metadata["versions"].items())
    machine = metadata["machine"]
    total = sum(r.elapsed_s for r in results)
    failed = [r.name for r in results if not r.passed]
    lines = []
    if metadata.get("complete") is False:
        lines.append(f"- INCOMPLETE run (interrupted): not run: "
                     f"{', '.join(metadata.get('not_run', [])) or 'unknown'}; only the studies "
                     "below ran, and their results are the ones beside this report")
    return lines + [
        f"- run: {metadata['date_utc']}, mode: {metadata.get('mode', 'full')}, "
        f"seed: {metadata['seed']}, total time: {total:.1f} s",
        f"- versions: {versions}",
        f"- machine: {machine['processor']}, {machine['cpus']} CPUs, "
        f"{machine['memory_gb']} GB, {machine['platform']}",
        f"- studies: {len(results)}, failed: {', '.join(failed) if failed else 'none'}",
    ]


def write_html(results: list[StudyResult], metadata: dict, out_dir: Path) -> Path:
    """``report.html``, self-contained, the sections of :func:`write_markdown` in its order."""
    parts = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>Results</title>",
        "<style>body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em}"
        "table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #bbb;"
        "padding:2px 6px;text-align:right}td:first-child{text-align:left}th{background:#eee}"
        "img{max-width:100%}"
        ".fail{color:#b00}.pass{color:#070}</style></head><body><h1>Results</h1><ul>",
    ]
    parts += [f"<li>{html.escape(line[2:])}</li>" for line in _metadata_lines(results, metadata)]
    parts.append("</ul>")
    parts.append(_html_table(headline_table(results)))
    for result in results:
        state = "pass" if result.passed else "fail"
        parts.append(f"<h2>{html.escape(result.title)}</h2>"
                     f"<p class='summary'>{html.escape(result.summary)}</p><p class='{state}'>"
                     f"{'passed' if result.passed else 'FAILED'}, {result.elapsed_s:.1f} s</p>")
        parts += [f"<p>{html.escape(note)}</p>" for note in result.notes]
        for table in result.tables:
            parts.append(_html_table(table))
        if result.checks:
            parts.append("<ul>")
            for c in result.checks:
                mark = "pass" if c.passed else "fail"
                parts.append(f"<li class='{mark}'>{'&#10003;' if c.passed else '&#10007;'} "
                             f"{html.escape(c.name)}: {html.escape(c.detail)}</li>")
            parts.append("</ul>")
        for path, caption in result.figures:
            parts.append(_html_figure(Path(path), caption))
        if result.animations:
            parts.append(f"<p>{html.escape(ANIMATIONS_INTRO)}</p><ul>")
            parts += [f"<li><a href='{html.escape(_relative(a.path, out_dir))}'>"
                      f"{html.escape(a.caption)}</a> ({html.escape(a.describe())})</li>"
                      for a in result.animations]
            parts.append("</ul>")
    parts.append("</body></html>")
    return write_atomic(out_dir / "report.html", "\n".join(parts))


def _html_table(table: Table) -> str:
    head = "".join(f"<th>{html.escape(c)}</th>" for c in table.headers())
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(cell)}</td>" for cell in row) + "</tr>"
        for row in table.formatted_rows()
    )
    note = f"<p><small>{html.escape(table.note)}</small></p>" if table.note else ""
    return (f"<h4>{html.escape(table.title)}</h4><table><tr>{head}</tr>{body}</table>{note}")


def _html_figure(path: Path, caption: str) -> str:
    if not path.exists():
        return f"<p class='fail'>missing figure {html.escape(str(path))}</p>"
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return (f"<figure><img src='data:image/png;base64,{data}'>"
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")
