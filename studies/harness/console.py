"""What the command lines show on a terminal: tqdm progress bars, with log lines above them.

:class:`TqdmProgress` is the studies' ``progress(label, done, total)`` callback:
one bar at a time (a new label closes the previous bar), removed when it is
full. It draws only when its stream is a terminal, so output redirected to a
file or a pipe holds the log lines and the results, not bar redraws.

:class:`TqdmLoggingHandler` writes each log record through ``tqdm.write``,
which clears the bar, prints the record on a line of its own and redraws the
bar below it: a log line never lands in the middle of a bar
("[####....] 1/5INFO ...").

tqdm's monitor thread is switched off (``tqdm.monitor_interval = 0``): a thread
of ours would be one more for every fork (a study that asks for start_method
"fork", numba's and BLAS's workers) to inherit.
"""

from __future__ import annotations

import logging
import sys

from tqdm import tqdm

tqdm.monitor_interval = 0
"""No tqdm monitor thread: a fork of a multi-threaded process can deadlock (Python 3.12 warns),
and a study may fork while a bar is open (start_method "fork")."""

BAR_FORMAT = "  {desc:<40.40} {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} [{elapsed}<{remaining}]"


def is_terminal(stream) -> bool:
    isatty = getattr(stream, "isatty", None)
    try:
        return bool(isatty and isatty())
    except ValueError:  # a closed stream
        return False


class TqdmLoggingHandler(logging.StreamHandler):
    """A logging handler that writes above the progress bars (``tqdm.write``)."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            tqdm.write(self.format(record), file=self.stream)
            self.flush()
        except RecursionError:
            raise
        except Exception:
            self.handleError(record)


class TqdmProgress:
    """``progress(label, done, total)`` drawn as a tqdm bar on ``stream`` (default stderr).

    Parameters
    ----------
    stream : text stream, optional
    enabled : bool, optional
        Default: whether ``stream`` is a terminal (quiet otherwise).
    """

    def __init__(self, stream=None, enabled: bool | None = None):
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = is_terminal(self.stream) if enabled is None else bool(enabled)
        self._bar: tqdm | None = None
        self._label = ""

    def __call__(self, label: str, done: int, total: int) -> None:
        if not self.enabled:
            return
        total = max(int(total), 1)
        if self._bar is None or label != self._label or total != self._bar.total:
            self.close()
            self._bar = tqdm(total=total, desc=label, file=self.stream, leave=False,
                             dynamic_ncols=True, bar_format=BAR_FORMAT)
            self._label = label
        self._bar.n = min(max(int(done), 0), total)
        self._bar.refresh()
        if done >= total:
            self.close()

    def close(self) -> None:
        """Remove the open bar (the main job calls it after each study)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
            self._label = ""
