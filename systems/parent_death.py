"""A process that dies with its parent: Linux's parent-death signal, armed once per process.

A worker process or a study's child process arms it at its start, so that a parent killed
with SIGKILL (which runs no exit path of its own) leaves no orphan running: the kernel sends
the child SIGKILL when the parent thread that started it ends. Elsewhere than Linux nothing
is armed, and the parent's own exit paths stop its children.
"""

from __future__ import annotations

import ctypes
import multiprocessing.forkserver
import os
import signal
import sys

PR_SET_PDEATHSIG = 1
"""prctl option: the signal the kernel sends this process when its parent thread ends."""


def arm_parent_death_signal() -> None:
    """SIGKILL this process when its parent dies (Linux; a no-op elsewhere).

    Raises
    ------
    OSError
        ``prctl`` refused (never seen on Linux; named so that a failure is not silent).
    """
    if not sys.platform.startswith("linux"):
        return
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) != 0:
        error = ctypes.get_errno()
        raise OSError(error, f"prctl(PR_SET_PDEATHSIG) failed: {os.strerror(error)}")


def release_fork_server() -> None:
    """In a process forked from multiprocessing's fork server: close this process's copy of
    the server's "alive" pipe (multiprocessing hands every child one).

    The server stops when every copy is closed; a child holding one keeps the server, its
    parent, alive after the process that started them died, so the parent-death signal never
    comes (and a pool worker holding both ends of its task queue never sees end of file).
    Released, the starting process's death stops the server, and the server's death kills
    each armed child. A child that later starts worker processes of its own under
    "forkserver" gets a server of its own. A no-op in any other process.
    """
    server = getattr(getattr(multiprocessing, "forkserver", None), "_forkserver", None)
    descriptor = getattr(server, "_forkserver_alive_fd", None)
    if descriptor is not None and getattr(server, "_forkserver_pid", None) is None:
        os.close(descriptor)
        server._forkserver_alive_fd = None
