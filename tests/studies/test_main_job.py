"""The whole main job in --quick mode: every study runs, the report is written, exit 0."""

import json

from studies import STUDIES
from studies.__main__ import README, main


def test_quick_main_job_writes_the_report_and_leaves_readme_alone(tmp_path, capsys):
    readme_before = README.read_text()
    assert main(["--quick", "--no-progress", "--seed", "7", "--out", str(tmp_path)]) == 0
    run = json.loads((tmp_path / "run.json").read_text())
    assert [s["name"] for s in run["studies"]] == [name for name, _ in STUDIES]
    assert all(s["passed"] for s in run["studies"])
    assert run["metadata"]["seed"] == 7 and run["metadata"]["mode"] == "quick"
    markdown = (tmp_path / "report.md").read_text()
    assert "The paper beside ours" in markdown and "versions: python" in markdown
    assert "data:image/png;base64," in (tmp_path / "report.html").read_text()
    for name, _ in STUDIES:
        assert (tmp_path / name / "summary.json").exists()
    assert README.read_text() == readme_before  # only a full run rewrites the results block
    assert "report:" in capsys.readouterr().out


def test_only_runs_the_named_study(tmp_path):
    assert main(["--quick", "--no-progress", "--only", "bench_monte_carlo",
                 "--out", str(tmp_path)]) == 0
    run = json.loads((tmp_path / "run.json").read_text())
    assert [s["name"] for s in run["studies"]] == ["bench_monte_carlo"]
