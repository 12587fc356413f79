"""A process that armed the parent-death signal dies when its parent is SIGKILLed."""

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CHILD = ("import sys, time; from pathlib import Path; "
         "from systems.parent_death import arm_parent_death_signal; "
         "arm_parent_death_signal(); Path(sys.argv[1]).touch(); time.sleep(60)")
PARENT = ("import subprocess, sys, time; "
          f"child = subprocess.Popen([sys.executable, '-c', {CHILD!r}, sys.argv[1]]); "
          "print(child.pid, flush=True); time.sleep(60)")


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state not in ("Z", "X")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux's prctl")
def test_the_child_dies_with_its_sigkilled_parent(tmp_path):
    armed = tmp_path / "armed"
    parent = subprocess.Popen([sys.executable, "-c", PARENT, str(armed)], cwd=ROOT, text=True,
                              stdout=subprocess.PIPE, env={**os.environ, "PYTHONPATH": str(ROOT)})
    child = int(parent.stdout.readline())
    deadline = time.monotonic() + 60
    while not armed.exists():  # the child has armed the signal
        assert time.monotonic() < deadline and parent.poll() is None
        time.sleep(0.05)
    assert _alive(child)
    parent.kill()
    parent.communicate(timeout=30)
    deadline = time.monotonic() + 10
    while _alive(child) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(child)
