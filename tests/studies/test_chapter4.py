"""The chapter-4 study in quick mode: runs, writes its figures, passes its own checks."""

from studies import chapter4
from studies.common import StudyConfig, run_study


def test_chapter4_quick(tmp_path):
    result = run_study(chapter4.NAME, chapter4.run, StudyConfig(out_dir=tmp_path, quick=True))
    assert result.passed, [c for c in result.checks if not c.passed]
    assert len(result.checks) >= 8
    assert all(path.exists() for path, _ in result.figures) and len(result.figures) == 3
    assert (tmp_path / "chapter4" / "summary.json").exists()
    assert (tmp_path / "chapter4" / "pendulum_controller.npz").exists()
