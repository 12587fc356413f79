"""Python child processes that die with the process that started them.

``run_python(["-m", module, ...])`` (or ``["-c", code, ...]``) is ``subprocess.run`` of this
interpreter with its output captured, except that the child cannot outlive its parent:

- it starts in its own process group (a terminal's Ctrl-C reaches only the parent), and
  that whole group (the child and anything it started there) is killed with SIGKILL when
  ``run_python`` is left by an exception: Ctrl-C, or SIGTERM, which the main job turns
  into the same interrupt (studies/__main__.py);
- on Linux it asks the kernel, before it runs any of its own code, for SIGKILL when its
  parent dies (``prctl(PR_SET_PDEATHSIG)``): a parent killed with SIGKILL, which runs no
  exit path, takes the child with it. The signal follows the parent *thread*: call
  ``run_python`` from a thread that lives as long as the child should (the main thread).
  A parent that died before the child armed the signal is noticed at once
  (its parent pid changed): the child exits with ``PARENT_GONE_EXIT`` without running.

The child is started as ``python -m studies.harness.child_process PARENT_PID ARGUMENTS``;
this module then runs the module or code of ARGUMENTS as ``__main__`` with ``sys.argv`` as
``python ARGUMENTS`` would set it. It imports nothing but the standard library.
"""

from __future__ import annotations

import os
import runpy
import signal
import subprocess
import sys
from collections.abc import Mapping, Sequence

from systems.parent_death import arm_parent_death_signal

LAUNCHER = "studies.harness.child_process"
PARENT_GONE_EXIT = 125
"""Exit status of a child whose parent died before the child could run."""


def run_python(arguments: Sequence[str], env: Mapping[str, str] | None = None,
               ) -> subprocess.CompletedProcess:
    """``python ARGUMENTS`` (``["-m", module, ...]`` or ``["-c", code, ...]``) to the end, its
    stdout and stderr captured as text, no stdin (it is not in the terminal's process
    group); a child that dies with this process (module doc).

    Raises ValueError if ARGUMENTS start with neither ``-m`` nor ``-c``.
    """
    arguments = [str(a) for a in arguments]
    if len(arguments) < 2 or arguments[0] not in ("-m", "-c"):
        raise ValueError(f"run_python arguments must start with '-m MODULE' or '-c CODE', "
                         f"got {arguments[:2]!r}")
    command = [sys.executable, "-m", LAUNCHER, str(os.getpid()), *arguments]
    process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True,
                               env=None if env is None else dict(env), start_new_session=True)
    try:
        stdout, stderr = process.communicate()
    except BaseException:
        kill_group(process)
        raise
    return subprocess.CompletedProcess(command, process.returncode, stdout, stderr)


def kill_group(process: subprocess.Popen) -> None:
    """SIGKILL to the process group of ``process`` (started with ``start_new_session``), then
    reap it. The group id cannot be reused before: ``process`` is not reaped yet."""
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except ProcessLookupError:  # the group is gone already
        pass
    process.wait()


def die_with_parent(parent: int) -> None:
    """In the child: SIGKILL when ``parent`` (this process's parent) dies (Linux); exit at
    once with PARENT_GONE_EXIT if it died already."""
    arm_parent_death_signal()
    if os.getppid() != parent:
        os._exit(PARENT_GONE_EXIT)


def _launch(argv: list[str]) -> None:
    """``PARENT_PID -m MODULE ARGS`` or ``PARENT_PID -c CODE ARGS``: the child's whole life."""
    die_with_parent(int(argv[0]))
    option, target, rest = argv[1], argv[2], argv[3:]
    if option == "-m":
        sys.argv = [target, *rest]
        runpy.run_module(target, run_name="__main__", alter_sys=True)
    else:
        sys.argv = ["-c", *rest]
        exec(compile(target, "<string>", "exec"), {"__name__": "__main__"})


if __name__ == "__main__":
    _launch(sys.argv[1:])
