"""Tell a user's Ctrl-C from a ``KeyboardInterrupt`` that a judge raises itself.

Both arrive as ``KeyboardInterrupt``. The first must stop the batch; the
second is the judge's fault and, like any exception of the judge, an error
record of that one sample (session.py). The difference: a Ctrl-C (or a
SIGTERM that a caller's handler turns into a ``KeyboardInterrupt``) is a
signal, and Python runs signal handlers only in the main thread.

:class:`InterruptWatch` therefore counts, while it is active, the SIGINT and
SIGTERM that reach this process's Python handlers, by wrapping each handler
that is a Python callable (the wrapper calls the original, so whatever it did
still happens). Nothing is wrapped outside the main thread, nor for a signal
that is ignored or has its default action (a supervised pool worker ignores
SIGINT): there, no signal can raise ``KeyboardInterrupt``, so every one is
the judge's own.
"""

from __future__ import annotations

import signal
import threading

WATCHED_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class InterruptWatch:
    """A context manager; ``count`` is the number of watched signals handled while active."""

    def __init__(self):
        self.count = 0
        self._previous: dict[int, object] = {}

    def __enter__(self) -> InterruptWatch:
        if threading.current_thread() is threading.main_thread():
            for signum in WATCHED_SIGNALS:
                handler = signal.getsignal(signum)
                if callable(handler):
                    signal.signal(signum, self._counting(handler))
                    self._previous[signum] = handler
        return self

    def _counting(self, handler):
        def counted(signum, frame):
            self.count += 1
            return handler(signum, frame)

        return counted

    def __exit__(self, *exc_info) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous.clear()
