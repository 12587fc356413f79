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
``python ARGUMENTS`` would set it.

A ``-m MODULE`` child with the parent's environment is not started as a new interpreter but
forked from multiprocessing's fork server (systems/process_pools.py), which has imported
Drake and every module registered with ``preload`` (the study children register theirs):
the child then skips the seconds an interpreter spends importing them, and is otherwise the
same: a fresh process (its own address space and peak memory, VmHWM, as a new interpreter
after the same imports), MODULE run as ``__main__``, its output captured, its own session
(process group), SIGKILL when the fork server, which lives as long as this process, dies.
"""

from __future__ import annotations

import os
import runpy
import signal
import subprocess
import sys
import tempfile
import traceback
from collections.abc import Mapping, Sequence
from pathlib import Path

from systems.parent_death import arm_parent_death_signal, release_fork_server
from systems.process_pools import worker_context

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
    if arguments[0] == "-m" and env is None:
        return _run_forked(arguments)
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


def _run_forked(arguments: list[str]) -> subprocess.CompletedProcess:
    """``python -m MODULE ARGS`` as a process forked from the fork server (module doc)."""
    with tempfile.TemporaryDirectory(prefix="child-") as directory:
        out, err = Path(directory) / "stdout", Path(directory) / "stderr"
        out.touch()
        err.touch()
        process = worker_context("forkserver").Process(
            target=_forked_child, args=(arguments[1], arguments[2:], str(out), str(err)),
            name=f"python -m {arguments[1]}")
        process.start()
        try:
            process.join()
        except BaseException:
            _kill_group_of(process.pid)
            process.join()
            raise
        return subprocess.CompletedProcess(["-m", *arguments[1:]], process.exitcode,
                                           out.read_text(errors="replace"),
                                           err.read_text(errors="replace"))


def _forked_child(module: str, rest: list[str], out: str, err: str) -> None:
    """In the forked child: own session, dies with the fork server, output to the files,
    MODULE as ``__main__`` (its SystemExit is the exit status)."""
    os.setsid()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # as in its own session: the parent kills it
    release_fork_server()  # the parent's death stops the server, whose death kills this child
    arm_parent_death_signal()
    for path, stream in ((out, sys.stdout), (err, sys.stderr)):
        stream.flush()
        descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        os.dup2(descriptor, stream.fileno())
        os.close(descriptor)
    sys.argv = [module, *rest]
    try:
        runpy.run_module(module, run_name="__main__", alter_sys=True)
    except SystemExit as done:
        code = done.code
        if not isinstance(code, int) and code is not None:
            print(code, file=sys.stderr)  # as the interpreter reports sys.exit("message")
        _exit(code if isinstance(code, int) else (0 if code is None else 1))
    except BaseException:
        traceback.print_exc()
        _exit(1)
    _exit(0)


def _exit(code: int) -> None:
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def _kill_group_of(pid: int | None) -> None:
    if pid is None:
        return
    try:
        os.killpg(pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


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
