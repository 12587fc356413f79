"""The command lines' terminal output: log lines above the progress bar, quiet off a terminal."""

import io
import logging

import pytest

from studies.harness.console import TqdmLoggingHandler, TqdmProgress
from studies.harness.environment import LOG_FORMAT


class Terminal(io.StringIO):
    def isatty(self):
        return True


@pytest.fixture
def logger():
    log = logging.getLogger("tests.console")
    log.propagate, log.level = False, logging.INFO
    yield log
    log.handlers.clear()


def _attach(log, stream):
    handler = TqdmLoggingHandler(stream)
    handler.setFormatter(logging.Formatter(LOG_FORMAT))
    log.addHandler(handler)


def test_log_lines_stand_on_their_own_lines_between_bar_redraws(logger):
    stream = Terminal()
    _attach(logger, stream)
    progress = TqdmProgress(stream)
    progress("batch", 1, 5)
    logger.info("the middle of a batch")
    progress("batch", 5, 5)
    logger.info("after the batch")
    # the terminal shows what follows the last carriage return of each line
    shown = [line.rsplit("\r", 1)[-1] for line in stream.getvalue().split("\n")]
    assert "INFO tests.console: the middle of a batch" in shown
    assert "INFO tests.console: after the batch" in shown
    assert "1/5" in stream.getvalue() and "5/5" in stream.getvalue()


def test_no_bar_when_the_stream_is_not_a_terminal(logger):
    stream = io.StringIO()
    _attach(logger, stream)
    progress = TqdmProgress(stream)
    progress("batch", 1, 5)
    logger.info("a log line")
    progress("batch", 5, 5)
    assert stream.getvalue() == "INFO tests.console: a log line\n"


def test_a_new_label_replaces_the_bar_and_close_removes_it():
    stream = Terminal()
    progress = TqdmProgress(stream)
    progress("first", 1, 3)
    progress("second", 1, 4)
    assert progress._label == "second" and progress._bar.total == 4
    progress.close()
    assert progress._bar is None
    progress("third", 1, 1)  # a full bar is removed at once
    assert progress._bar is None


def test_a_bar_starts_no_thread_that_a_worker_pool_fork_would_copy():
    import threading

    progress = TqdmProgress(Terminal())
    progress("batch", 1, 5)
    assert "tqdm_monitor" not in {t.name for t in threading.enumerate()}
    progress.close()
