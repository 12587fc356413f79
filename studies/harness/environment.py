"""The studies' execution environment: where parallel work runs, and what the command lines log.

``--executor`` / ``--scheduler`` become :class:`~systems.executors.ExecutorOptions`
(:func:`executor_options_from_arguments`); :func:`study_executor` opens the
executor they choose for a study or for a whole main-job run;
:func:`configure_logging` sets up the command lines' log lines.
"""

from __future__ import annotations

import argparse
import logging
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import replace

from studies.harness.config import StudyConfig
from studies.harness.console import TqdmLoggingHandler
from systems.errors import ParameterError
from systems.executors import DASK, LOCAL, ExecutorOptions, open_executor


def executor_options_from_arguments(parser: argparse.ArgumentParser,
                                    args: argparse.Namespace) -> ExecutorOptions:
    """``--executor`` / ``--scheduler`` as ExecutorOptions; a bad pair is a usage error (exit 2)."""
    kind = args.executor or (DASK if args.scheduler is not None else LOCAL)
    try:
        return ExecutorOptions(kind=kind, scheduler=args.scheduler)
    except ParameterError as error:
        parser.error(f"--executor {kind} --scheduler {args.scheduler}: {error}")


class _WarningsFromDask(logging.Filter):
    """Passes Dask's records from WARNING up: its scheduler and nannies log every connection
    at INFO (a filter on the handler: importing distributed resets its loggers' levels)."""

    def filter(self, record: logging.LogRecord) -> bool:
        return record.levelno >= logging.WARNING or not record.name.startswith("distributed")


LOG_FORMAT = "%(levelname)s %(name)s: %(message)s"


def configure_logging() -> None:
    """The command lines' logging: INFO from the toolkit, WARNING and above from Dask, each
    record on a line of its own above the progress bar (studies/harness/console.py), on stderr."""
    logging.basicConfig(level=logging.INFO, format=LOG_FORMAT,
                        handlers=[TqdmLoggingHandler()])
    for handler in logging.getLogger().handlers:
        handler.addFilter(_WarningsFromDask())


@contextmanager
def study_executor(config: StudyConfig) -> Iterator[StudyConfig]:
    """``config`` with its executor open (if its options choose Dask and none is open yet);
    the executor is shut down when the block ends.

    Raises ExecutorStartError if the Dask cluster cannot be started or reached.
    """
    if config.executor is not None or config.executor_options.kind == LOCAL:
        yield config
        return
    with open_executor(config.executor_options) as executor:
        yield replace(config, executor=executor)
