"""Ctrl-C and SIGTERM for the main job: both interrupt it the same way, never half-way
through its final steps.

While :meth:`Interrupts.installed` is active (in the main thread), SIGINT and SIGTERM
raise ``KeyboardInterrupt`` (what every part of the toolkit already handles as Ctrl-C:
the Monte-Carlo runner stops its workers, a child process's group is killed), and the
signal is remembered: :attr:`Interrupts.exit_status` is 128 + its number, 130 for
SIGINT and 143 for SIGTERM (the shell's convention). Inside :meth:`Interrupts.deferred`
a signal only is recorded (:attr:`Interrupts.pending`), so that the critical section
(writing the report, ``run.json``, the marker, the ``latest`` link) runs to its end; a
second Ctrl-C during the handling of the first is deferred the same way.

A process forked while the handlers are installed (a worker of a process pool) gets
SIGTERM's default action back when it receives one: a pool that terminates its workers
still can.
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

HANDLED = (signal.SIGINT, signal.SIGTERM)


class Interrupts:
    """Which of SIGINT / SIGTERM interrupted the job, and deferral of them (module doc)."""

    def __init__(self):
        self.received: int | None = None
        self.pending: list[int] = []
        self._deferring = False
        self._pid = os.getpid()

    @property
    def exit_status(self) -> int:
        """128 + the number of the last signal received (130, Ctrl-C, if none was)."""
        return 128 + int(self.received or signal.SIGINT)

    @property
    def name(self) -> str:
        """"Ctrl-C (SIGINT)" or "SIGTERM": what interrupted the job, for its messages."""
        return "SIGTERM" if self.received == signal.SIGTERM else "Ctrl-C (SIGINT)"

    def _handle(self, signum: int, frame) -> None:
        if os.getpid() != self._pid and signum == signal.SIGTERM:  # a forked worker
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)
            return
        self.received = signum
        if self._deferring:
            self.pending.append(signum)
            return
        raise KeyboardInterrupt

    @contextmanager
    def installed(self) -> Iterator[Interrupts]:
        """The handlers for the block (main thread only; elsewhere the block runs as is)."""
        if threading.current_thread() is not threading.main_thread():
            yield self
            return
        previous = {s: signal.signal(s, self._handle) for s in HANDLED}
        try:
            yield self
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)

    @contextmanager
    def deferred(self) -> Iterator[list[int]]:
        """SIGINT / SIGTERM only recorded in the block; yields :attr:`pending`."""
        outer = self._deferring
        self._deferring = True
        try:
            yield self.pending
        finally:
            self._deferring = outer
