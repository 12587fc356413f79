"""The report: headline rows, Markdown and self-contained HTML, and the README block."""

import re

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from diagrams.animation import Animation  # noqa: E402
from studies.harness.formatting import markdown_text
from studies.harness.metadata import environment_metadata
from studies.harness.report import (  # noqa: E402,E501
    README_BEGIN,
    README_END,
    RESULTS_PAGE,
    update_readme,
    write_html,
    write_markdown,
)
from studies.harness.results import StudyResult, Table
from tests.studies.harness.test_formatting import HOSTILE_NAMES, unescaped_pipes

SUMMARY = "A demo: one table, one figure, one check; judged by the check."


def _result(tmp_path):
    figure_path = tmp_path / "fig.png"
    plt.figure(figsize=(1, 1))
    plt.plot([0, 1])
    plt.savefig(figure_path)
    plt.close("all")
    result = StudyResult("demo", "Demo study", summary=SUMMARY, elapsed_s=1.5)
    result.tables.append(Table("t", ["a", "b"], [[1, 2.5]]))
    result.figures.append((figure_path, "a line"))
    result.compare("pendulum", "CPU time s", 2.01, 0.0201)
    result.check("reaches goal", True, "error 1e-6")
    return result


def test_compare_computes_ratio_and_check_records_failures():
    result = StudyResult("x", "X")
    result.compare("e", "q", 4.0, 1.0)
    result.compare("e", "q", "n/a", 1.0)
    assert result.headline[0][4] == 0.25
    assert result.headline[1][4] != result.headline[1][4]  # NaN for non-numeric
    assert result.passed
    result.check("bad", False, "detail")
    assert not result.passed


def test_markdown_and_html_hold_tables_checks_and_embedded_figures(tmp_path):
    metadata = environment_metadata(7)
    result = _result(tmp_path)
    markdown = write_markdown([result], metadata, tmp_path).read_text()
    assert "| pendulum | CPU time s | 2.01 | 0.0201 | 0.01 |" in markdown
    assert "- [x] reaches goal: error 1e-6" in markdown and "seed: 7" in markdown
    html = write_html([result], metadata, tmp_path).read_text()
    assert "data:image/png;base64," in html and "<td>0.0201</td>" in html


def test_update_readme_replaces_only_the_block(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{README_BEGIN}\nold\n{README_END}\noutro\n")
    metadata = {**environment_metadata(3), "total_s": 12.0}
    assert update_readme(readme, [_result(tmp_path)], metadata)
    text = readme.read_text()
    assert text.startswith("intro\n") and text.endswith("outro\n") and "old" not in text
    assert "| pendulum | CPU time s | 2.01 | 0.0201 | 0.01 |" in text
    plain = tmp_path / "plain.md"
    plain.write_text("no block")
    assert not update_readme(plain, [], metadata)


def test_animations_are_linked_not_embedded(tmp_path):
    metadata = environment_metadata(7)
    result = _result(tmp_path)
    (tmp_path / "demo").mkdir()
    page = tmp_path / "demo" / "animation_demo.html"
    page.write_text("<html>" + "x" * 10_000 + "</html>")
    result.animations.append(Animation(page, "a replay", 61, 30.0, 1.0, (0.0, 2.0)))
    markdown = write_markdown([result], metadata, tmp_path).read_text()
    assert "- [a replay](demo/animation_demo.html) (61 frames at 30 fps" in markdown
    html = write_html([result], metadata, tmp_path).read_text()
    assert "<a href='demo/animation_demo.html'>a replay</a>" in html
    assert "x" * 1000 not in html


def test_the_headline_sets_ours_to_the_papers_printed_precision(tmp_path):
    result = StudyResult("x", "X")
    result.compare("pendulum", "S_stage1[1,1]", 230.8806, 230.88064512)
    result.compare("pendulum", "CPU s", 2.01, 0.0223473)
    result.compare("pendulum", "runs", "1000/1000 (plotted)", "1000/1000")
    markdown = write_markdown([result], environment_metadata(1), tmp_path).read_text()
    assert "| pendulum | S_stage1\\[1,1\\] | 230.8806 | 230.8806 | 1.0000002 |" in markdown
    assert "| pendulum | CPU s | 2.01 | 0.0223 | 0.0111 |" in markdown
    assert "| pendulum | runs | 1000/1000 (plotted) | 1000/1000 | - |" in markdown


def test_names_reach_report_md_as_literal_text(tmp_path):
    """A plant or state name (a URDF robot's name is user input) never becomes markup."""
    names = HOSTILE_NAMES
    figure = tmp_path / "fig (1)].png"
    plt.figure(figsize=(1, 1))
    plt.savefig(figure)
    plt.close("all")
    result = StudyResult("demo", names[0], elapsed_s=1.0)
    result.tables.append(Table(names[1], ["plant", *names[2:4]], [[n, n, 1.5] for n in names],
                               note=names[4]))
    result.figures.append((figure, names[3]))
    result.notes.append(names[4])
    result.compare(names[0], names[2], 1.0, 2.0)
    result.check(names[3], True, names[1])
    result.animations.append(Animation(figure, names[3], 2, 30.0, 1.0, (0.0, 1.0)))
    markdown = write_markdown([result], environment_metadata(7), tmp_path).read_text()
    assert "<script" not in markdown and "<img" not in markdown
    lines = markdown.splitlines()
    rows = [line for line in lines if line.startswith("|")]
    assert len(rows) == 3 + 2 + len(names)  # headline header, rule, row; table header, rule
    assert [unescaped_pipes(row) for row in rows] == [6] * 3 + [4] * (2 + len(names))
    image = next(line for line in lines if line.startswith("!["))
    assert re.fullmatch(r"!\[[^()]*\]\(fig%20%281%29%5D\.png\)", image.replace("\\](", "")), image
    assert "- [x] " in markdown and f"## {markdown_text(names[0])}" in markdown


def test_each_section_opens_with_its_summary(tmp_path):
    """In report.md, report.html and the results page the study's summary comes right after
    its heading, before its status, notes and tables."""
    metadata = {**environment_metadata(7), "total_s": 3.0}
    result = _result(tmp_path)
    result.notes.append("a note")
    markdown = write_markdown([result], metadata, tmp_path).read_text()
    section = markdown.split("## Demo study\n", 1)[1]
    assert section.startswith(f"\n{SUMMARY}\n\nStatus: ")
    assert section.index(SUMMARY) < section.index("a note") < section.index("**t**")
    html = write_html([result], metadata, tmp_path).read_text()
    assert f"<h2>Demo study</h2><p class='summary'>{SUMMARY}</p><p class='pass'>" in html
    readme = tmp_path / "README.md"
    readme.write_text(f"{README_BEGIN}\n{README_END}\n")
    assert update_readme(readme, [result], metadata)
    page = (tmp_path / RESULTS_PAGE).read_text().split("## Demo study\n", 1)[1]
    assert page.startswith(f"\n{SUMMARY}\n\nStudy `demo`: ")
