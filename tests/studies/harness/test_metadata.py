"""What a study's output records: a child process's peak memory is its own."""

import subprocess
import sys

import numpy as np

from studies.harness.metadata import peak_rss_mb

PARENT_BALLAST_MB = 300
CHILD_CEILING_MB = 200  # a bare interpreter importing numpy is far below this


def test_peak_rss_of_a_child_is_its_own_not_its_parents():
    ballast = np.ones(PARENT_BALLAST_MB * 2**20 // 8)
    code = "from studies.harness.metadata import peak_rss_mb; print(peak_rss_mb())"
    child = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True)
    assert float(child.stdout) < CHILD_CEILING_MB
    assert peak_rss_mb() >= PARENT_BALLAST_MB
    del ballast
