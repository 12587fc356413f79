"""SIGINT and SIGTERM interrupt the main job alike, deferred in its critical sections."""

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from studies.harness.interrupts import Interrupts


def test_sigterm_raises_keyboard_interrupt_and_sets_status_143():
    interrupts = Interrupts()
    with interrupts.installed(), pytest.raises(KeyboardInterrupt):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)
    assert interrupts.exit_status == 143 and interrupts.name == "SIGTERM"
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # restored


def test_signals_in_a_deferred_block_are_recorded_and_the_block_finishes():
    interrupts = Interrupts()
    finished = False
    with interrupts.installed():
        with interrupts.deferred() as pending:
            os.kill(os.getpid(), signal.SIGINT)
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.05)
            finished = True
    assert finished and pending == [signal.SIGINT, signal.SIGTERM]
    assert interrupts.exit_status == 143


FORKED_WORKER = textwrap.dedent("""
    import os, signal, time
    from studies.harness.interrupts import Interrupts
    with Interrupts().installed():
        pid = os.fork()
        if pid == 0:  # the child: SIGTERM must kill it, not raise
            try:
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(5)
            finally:
                os._exit(0)
        _, status = os.waitpid(pid, 0)
    print(os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGTERM)
""")


def test_a_forked_worker_still_dies_of_sigterm():
    """A pool terminates its workers with SIGTERM: the job's handler must not turn that into
    a KeyboardInterrupt in a forked child (a fresh single-threaded process forks here)."""
    done = subprocess.run([sys.executable, "-c", FORKED_WORKER], capture_output=True,
                          text=True, cwd=Path(__file__).resolve().parents[3], timeout=60)
    assert done.returncode == 0 and done.stdout == "True\n", done.stderr
