"""How a study runs: ``run_study`` (timed, its summary written) and its command line ``study_main``.

A study is a module with ``run(config: StudyConfig) -> StudyResult`` and
``main(argv=None) -> int`` (``return study_main(NAME, TITLE, run, argv)``).
``run`` writes figures and data under ``config.out_dir / NAME`` and returns
tables and checks; ``python -m studies`` collects them into the report.
A failed check makes the run exit 1; results that cannot be written exit
``WRITE_FAILED_EXIT`` (3, studies/harness/files.py); bad options 2. ``StudyResult.animations`` holds
the study's Meshcat replays (``diagrams.animation.animate_runs``), which the
report links; the configuration is studies/harness/config.py, the result
studies/harness/results.py.

Parallel work goes to ``config.executor`` (``run_monte_carlo(...,
executor=config.executor)``): None runs each runner's own local process
pool; ``--executor dask`` (a LocalCluster) or ``--scheduler ADDRESS`` (an
existing Dask cluster) make :func:`study_executor` open a Dask executor
(systems/executors.py) for the run, once for all studies of the main job.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from studies.harness.config import DEFAULT_OUT, DEFAULT_SEED, SEED_LIMIT, USAGE_EXIT, StudyConfig
from studies.harness.console import TqdmProgress
from studies.harness.environment import (
    configure_logging,
    executor_options_from_arguments,
    study_executor,
)
from studies.harness.files import (
    WRITE_FAILED_EXIT,
    ResultsWriteError,
    as_write_failure,
    write_atomic,
)
from studies.harness.metadata import environment_metadata
from studies.harness.results import StudyResult
from studies.harness.run_directory import OutDirectoryError, check_out_directory
from systems.errors import ExecutorStartError
from systems.executors import EXECUTOR_KINDS, ExecutorOptions


def seed_argument(text: str) -> int:
    """``--seed``: an integer in [0, 2^63) (argparse turns the error into exit status 2)."""
    try:
        seed = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if not 0 <= seed < SEED_LIMIT:
        raise argparse.ArgumentTypeError(f"must lie in [0, 2^63), got {seed}")
    return seed


def out_argument(text: str) -> Path:
    """``--out``: a directory path; an empty (or blank) one is refused (argparse: exit status
    2), since ``Path("")`` is the current directory."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"must name a directory, got {text!r}; give a path "
                                         f"such as {str(DEFAULT_OUT)!r} (use '.' for the "
                                         "current directory)")
    return Path(text)


def add_common_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true", help="small sizes (what the tests run)")
    parser.add_argument("--seed", type=seed_argument, default=DEFAULT_SEED,
                        help=f"seed of every draw, an integer in [0, 2^63) (default "
                        f"{DEFAULT_SEED})")
    parser.add_argument("--out", type=out_argument, default=DEFAULT_OUT,
                        help="results directory (not empty)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    parser.add_argument("--executor", choices=EXECUTOR_KINDS, default=None,
                        help="where Monte-Carlo runs go: 'local' (default: this machine's "
                        "process pool) or 'dask' (a Dask LocalCluster, or the cluster of "
                        "--scheduler)")
    parser.add_argument("--scheduler", metavar="ADDRESS", default=None,
                        help="address of an existing Dask scheduler, e.g. tcp://host:8786 "
                        "(implies --executor dask)")


def config_from_arguments(args: argparse.Namespace) -> StudyConfig:
    return StudyConfig(
        out_dir=args.out,
        seed=args.seed,
        quick=args.quick,
        progress=None if args.no_progress else TqdmProgress(),
        executor_options=getattr(args, "executor_options", ExecutorOptions()),
    )


SUMMARY_CHECK = "its section opens with a summary of what it shows"
"""The harness's check on a study whose result has no summary (StudyResult.summary)."""


def write_study_outputs(result: StudyResult, config: StudyConfig) -> Path:
    """results/<name>/summary.json and summary.md for one study."""
    directory = config.study_dir(result.name)
    summary = {
        "name": result.name,
        "title": result.title,
        "summary": result.summary,
        "passed": result.passed,
        "elapsed_s": result.elapsed_s,
        "metadata": environment_metadata(config.seed),
        "quick": config.quick,
        "executor": config.executor_options.describe(),
        "tables": [{"title": t.title, "records": t.to_records(), "note": t.note}
                   for t in result.tables],
        "checks": [{"name": c.name, "passed": c.passed, "detail": c.detail}
                   for c in result.checks],
        "figures": [str(p) for p, _ in result.figures],
        "animations": [{"path": str(a.path), "caption": a.caption, "frames": a.frames,
                        "frames_per_second": a.frames_per_second,
                        "playback_speed": a.playback_speed,
                        "simulated_interval": list(a.simulated_interval)}
                       for a in result.animations],
        "notes": result.notes,
        "headline": result.headline,
    }
    write_atomic(directory / "summary.json", json.dumps(summary, indent=2,
                                                       default=_json_default))
    return directory


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serializable: {type(value)}")


def run_study(name: str, run: Callable[[StudyConfig], StudyResult],
              config: StudyConfig, title: str = "") -> StudyResult:
    """Run one study, time it, write its summary.

    A study that raises (an Exception; Ctrl-C still stops everything) becomes a
    failed result whose check names the exception, so the other studies of a
    main-job run still run and the report says what broke; but an error that means the
    results cannot be written (a full disk, a file-size limit, a read-only results
    directory: ``as_write_failure``) is raised as ResultsWriteError, as is a failed write
    of the summary: no later study could write either. A result without a ``summary`` (what
    its report section shows) fails the harness's check ``SUMMARY_CHECK``.
    """
    start = time.perf_counter()
    try:
        with study_executor(config) as running:
            result = run(running)
    except Exception as error:
        failure = as_write_failure(error, config.out_dir)
        if failure is not None:
            raise failure from None
        logging.getLogger(f"studies.{name}").error("study %s raised:\n%s", name,
                                                   traceback.format_exc())
        result = StudyResult(name, title or name, summary=(
            f"Study {name} raised an exception before it finished; this section holds only "
            "the failed check that names it."))
        result.check("ran to the end without an exception", False,
                     f"{type(error).__name__}: {error}")
    if not result.summary.strip():
        result.check(SUMMARY_CHECK, False, "StudyResult.summary is empty: the study's run must "
                     "say what its section shows")
    result.elapsed_s = time.perf_counter() - start
    write_study_outputs(result, config)
    return result


def _module_name(module: str) -> str:
    """``module``, or under ``python -m`` the name the interpreter ran as ``__main__``."""
    spec = getattr(sys.modules.get(module), "__spec__", None)
    return spec.name if module == "__main__" and spec is not None else module


def study_main(name: str, title: str, run: Callable[[StudyConfig], StudyResult],
               argv: Sequence[str] | None = None) -> int:
    """Command line of one study: ``python -m <its package> [--quick] [--seed S] [--out DIR]``
    (``studies.chapter2``, ``studies.bench.trajopt``: the module of ``run``, less ``.study``)."""
    module = _module_name(run.__module__).removesuffix(".study")
    parser = argparse.ArgumentParser(prog=f"python -m {module}", description=title)
    add_common_arguments(parser)
    args = parser.parse_args(argv)
    args.executor_options = executor_options_from_arguments(parser, args)
    try:
        args.out = check_out_directory(args.out)
    except OutDirectoryError as error:
        parser.error(str(error))
    configure_logging()
    config = config_from_arguments(args)
    try:
        with study_executor(config) as running:
            result = run_study(name, run, running, title)
    except ExecutorStartError as error:
        print(f"error: {error}", file=sys.stderr)
        return USAGE_EXIT
    except ResultsWriteError as error:
        print(f"error: {error}", file=sys.stderr)
        return WRITE_FAILED_EXIT
    for table in result.tables:
        print(table.to_markdown(), end="\n\n")
    for check in result.checks:
        print(f"[{'PASS' if check.passed else 'FAIL'}] {check.name} {check.detail}")
    print(f"{name}: {'passed' if result.passed else 'FAILED'} in {result.elapsed_s:.1f} s")
    return 0 if result.passed else 1
