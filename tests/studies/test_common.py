"""The study contract's helpers: tables, memory measurement, seeded streams."""

import subprocess
import sys

import numpy as np

from studies.common import StudyConfig, Table, peak_rss_mb

PARENT_BALLAST_MB = 300
CHILD_CEILING_MB = 200  # a bare interpreter importing numpy is far below this


def test_markdown_escapes_pipes_inside_cells():
    text = Table("t", ["case", "value"], [["|w| <= 0.01", 1.5]]).to_markdown()
    assert "| \\|w\\| <= 0.01 | 1.5 |" in text


def test_peak_rss_of_a_child_is_its_own_not_its_parents():
    ballast = np.ones(PARENT_BALLAST_MB * 2**20 // 8)
    code = "from studies.common import peak_rss_mb; print(peak_rss_mb())"
    child = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True)
    assert float(child.stdout) < CHILD_CEILING_MB
    assert peak_rss_mb() >= PARENT_BALLAST_MB
    del ballast


def test_seeded_streams_are_reproducible_and_independent():
    config = StudyConfig(seed=5)
    assert np.array_equal(config.rng(1).random(3), StudyConfig(seed=5).rng(1).random(3))
    assert not np.array_equal(config.rng(1).random(3), config.rng(2).random(3))
