"""The main job: ``python -m studies`` runs every study into a fresh run directory with its report.

Each run writes only under ``--out`` (default ``results/``), into its own new
directory ``<out>/run-<UTC time>/`` (studies/harness/run_directory.py): one
subdirectory per study, ``run.json``, ``report.md`` and ``report.html``, each file
written whole or not at all (studies/harness/files.py).
The directory holds an ``INCOMPLETE`` marker until every study has run and the report
and then ``run.json`` (``"complete": true``) are written; then the marker is removed
and ``<out>/latest`` points at the run. An interrupted run (Ctrl-C or SIGTERM: the
same) keeps its marker, which says what was not run, reports what it finished, and
leaves ``latest`` and every earlier run as they were; an interrupt during those final
steps, or a second one while the first is handled, waits until they are done. A run
that cannot write its results, or whose directory was removed or replaced while it
ran, stops with one line naming the file, keeps its marker (saying why, where it can
still be written) and publishes nothing. The README's results block is rewritten only
with ``--update-readme``, and only from a complete full run of every study that passed.

Chapters run at full size unless ``--quick``; benchmarks always run in their
quick mode here (``python -m studies.bench.<name>`` runs one at full size,
``python -m studies.bench`` all of them).

``--executor dask`` runs the Monte-Carlo batches of every study on one Dask
LocalCluster started for the run (and stopped at its end); ``--scheduler
ADDRESS`` on an existing Dask cluster (systems/executors.py). ``run.json``
records which.

On a terminal, progress bars (tqdm) with the log lines above them
(studies/harness/console.py); the job ends with one summary line per study
(:func:`summary_lines`) and the report's path. The report links each study's
animations (Meshcat replays of its closed loops, studies/harness/animations.py).

Exit status: 0 all studies passed; 1 a study failed one of its checks (or
raised); 2 bad options or an executor that cannot start (nothing is run); 3 the
results could not be written (a full disk, a file-size limit, a read-only or vanished
run directory: the message names the path); 130 interrupted by Ctrl-C (SIGINT), 143
by SIGTERM (128 + the signal's number), also when the interrupt came during the final
steps, which are then completed first (the message says the run is complete).
"""

from __future__ import annotations

import argparse
import importlib
import json
import logging
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from studies import STUDIES
from studies.harness.cli import add_common_arguments, config_from_arguments, run_study
from studies.harness.config import USAGE_EXIT, StudyConfig
from studies.harness.environment import (
    configure_logging,
    executor_options_from_arguments,
    study_executor,
)
from studies.harness.files import WRITE_FAILED_EXIT, ResultsWriteError, write_atomic
from studies.harness.interrupts import Interrupts
from studies.harness.metadata import environment_metadata
from studies.harness.report import update_readme, write_html, write_markdown
from studies.harness.results import StudyResult
from studies.harness.run_directory import (
    DirectoryIdentity,
    OutDirectoryError,
    check_out_directory,
    check_run_directory,
    create_run_directory,
    directory_identity,
    mark_complete,
    mark_incomplete,
)
from systems.errors import ExecutorStartError

README = Path(__file__).resolve().parents[1] / "README.md"
INTERRUPTED_EXIT = 130
"""Exit status after Ctrl-C (SIGINT); 143 after SIGTERM (studies/harness/interrupts.py)."""
TERMINATED_EXIT = 143

_log = logging.getLogger("studies")


def _parse(argv: Sequence[str] | None) -> argparse.Namespace:
    names = [name for name, _ in STUDIES]
    parser = argparse.ArgumentParser(
        prog="python -m studies",
        description="Run every study of the paper (and beyond) into a fresh run directory "
                    "under --out, with its report.",
    )
    add_common_arguments(parser)
    parser.add_argument(
        "--only", action="append", default=[], metavar="NAME",
        help=f"run only these studies (repeat or comma-separate); one of: {', '.join(names)}",
    )
    parser.add_argument("--update-readme", action="store_true",
                        help="rewrite README.md's results block from this run (needs a full run "
                        "of every study; only if all pass)")
    parser.add_argument("--list", action="store_true", help="list the studies and exit")
    args = parser.parse_args(argv)
    args.selected = _selected(parser, args.only, names)
    if args.update_readme and (args.quick or args.only):
        parser.error("--update-readme needs a full run of every study: drop --quick and --only")
    args.executor_options = executor_options_from_arguments(parser, args)
    if not args.list:
        try:
            args.out = check_out_directory(args.out)
        except OutDirectoryError as error:
            parser.error(str(error))
    return args


def _selected(parser: argparse.ArgumentParser, only: list[str], names: list[str]) -> list[str]:
    selected = []
    for item in only:
        parts = [part.strip() for part in item.split(",")]
        if not any(parts) or not all(parts):
            parser.error(f"--only {item!r} is malformed: give study names separated by "
                         f"commas, from: {', '.join(names)}")
        selected += parts
    unknown = [n for n in selected if n not in names]
    if unknown:
        parser.error(f"unknown study {', '.join(unknown)}; choose from: {', '.join(names)}")
    return [name for name in names if name in selected] if selected else names


def main(argv: Sequence[str] | None = None) -> int:
    args = _parse(argv)
    if args.list:
        for name, module in STUDIES:
            print(f"{name:20s} {module}")
        return 0
    configure_logging()
    interrupts = Interrupts()
    with interrupts.installed():
        try:
            with study_executor(config_from_arguments(args)) as config:
                return _run_all(args, config, interrupts)
        except ExecutorStartError as error:  # raised before any study ran
            print(f"error: {error}", file=sys.stderr)
            return USAGE_EXIT
        except ResultsWriteError as error:  # the run directory could not be made
            print(f"error: {error}", file=sys.stderr)
            return WRITE_FAILED_EXIT
        except KeyboardInterrupt:  # before the run directory existed, or while the executor
            print(f"interrupted by {interrupts.name}", file=sys.stderr)  # was shut down
            return interrupts.exit_status


def _run_all(args: argparse.Namespace, config: StudyConfig, interrupts: Interrupts) -> int:
    """Every selected study into a fresh run directory, on ``config.executor``."""
    mode = "quick" if config.quick else "full"
    run_dir = create_run_directory(args.out, {"seed": config.seed, "mode": mode,
                                              "studies": args.selected})
    run = _Run(run_dir, directory_identity(run_dir), config, mode, time.perf_counter())
    try:
        return _run_studies(args, run, replace(config, out_dir=run_dir), interrupts)
    finally:
        run.identity.close()


def _run_studies(args: argparse.Namespace, run: _Run, config: StudyConfig,
                 interrupts: Interrupts) -> int:
    """The studies, then the final steps (signals deferred); the exit status."""
    run_dir = run.directory
    results: list[StudyResult] = []
    try:
        for name, module_name in STUDIES:  # all imported first: the fork server, started by the
            if name in args.selected:  # first study that needs it, preloads what they register
                importlib.import_module(module_name)
        for name, module_name in STUDIES:
            if name in args.selected:
                check_run_directory(run_dir, run.identity)
                results.append(_run_one(name, module_name, config))
        with interrupts.deferred() as pending:  # the final steps run to their end
            metadata, markdown, html_path = _finish(run, results, [])
            latest = _point_latest(run)
    except KeyboardInterrupt:
        return _interrupted(run, results, args.selected, interrupts)
    except ResultsWriteError as error:
        return _write_failed(run, error)
    failed = [r.name for r in results if not r.passed]
    if pending:
        print(f"{interrupts.name} while the run was being completed: the run {run_dir} is "
              "complete; nothing else is done", file=sys.stderr)
        return interrupts.exit_status
    if args.update_readme:
        _update_readme(results, metadata, failed)
    print("\n".join(summary_lines(results)))
    print(f"report: {markdown} and {html_path} ({metadata['total_s']:.1f} s)"
          + (f"; {latest} points at this run" if latest else ""))
    if failed:
        print(f"FAILED studies: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


@dataclass(frozen=True)
class _Run:
    """One main-job run: its directory (and the identity it had when made), how it runs."""

    directory: Path
    identity: DirectoryIdentity
    config: StudyConfig
    mode: str
    start: float


def _interrupted(run: _Run, results: list[StudyResult], selected: list[str],
                 interrupts: Interrupts) -> int:
    """The partial run: marker first (it says why), then its report and run.json; a second
    interrupt waits until they are written."""
    missing = [n for n in selected if n not in {r.name for r in results}]
    with interrupts.deferred():
        try:
            check_run_directory(run.directory, run.identity)
            mark_incomplete(run.directory, f"interrupted by {interrupts.name}; not run: "
                            f"{', '.join(missing) or 'none (interrupted while finishing)'}")
            _finish(run, results, missing)
        except ResultsWriteError as error:
            return _write_failed(run, error)
    print(f"interrupted by {interrupts.name}: {len(results)} of {len(selected)} studies "
          f"finished; the partial run is {run.directory} (marked INCOMPLETE); earlier runs "
          "are unchanged", file=sys.stderr)
    return interrupts.exit_status


def _write_failed(run: _Run, error: ResultsWriteError) -> int:
    """One line, the marker saying why (if it can still be written), WRITE_FAILED_EXIT."""
    try:
        mark_incomplete(run.directory, f"failed: {error}")
        note = "it is marked INCOMPLETE"
    except ResultsWriteError:
        note = "its INCOMPLETE marker could not be updated either"
    print(f"error: {error} (the run {run.directory} is not complete: {note}; earlier runs "
          "and latest are unchanged)", file=sys.stderr)
    return WRITE_FAILED_EXIT


def _run_one(name: str, module_name: str, config) -> StudyResult:
    module = importlib.import_module(module_name)
    study_config = replace(config, quick=True) if name.startswith("bench_") else config
    _log.info("running %s", name)
    try:
        result = run_study(name, module.run, study_config, getattr(module, "TITLE", name))
    finally:
        close = getattr(config.progress, "close", None)
        if close is not None:  # a bar left open by the study (it need not reach its total)
            close()
    _log.info("%s %s in %.1f s", name, "passed" if result.passed else "FAILED",
              result.elapsed_s)
    return result


def summary_lines(results: list[StudyResult]) -> list[str]:
    """One line per study: status, time, checks, what it produced, its first failed check."""
    width = max((len(r.name) for r in results), default=0)
    lines = []
    for r in results:
        failed = [c for c in r.checks if not c.passed]
        line = (f"{r.name:<{width}}  {'passed' if r.passed else 'FAILED'}  "
                f"{r.elapsed_s:7.1f} s  checks {len(r.checks) - len(failed)}/{len(r.checks)}  "
                f"tables {len(r.tables)}  figures {len(r.figures)}  "
                f"animations {len(r.animations)}")
        if failed:
            line += f"  first failed: {failed[0].name}"
        lines.append(line)
    return lines


def _finish(run: _Run, results: list[StudyResult], missing: list[str],
            ) -> tuple[dict, Path, Path]:
    """The report of what ran, then run.json (``missing`` studies make it incomplete): a
    run.json that says complete comes only after its report; every file written whole."""
    check_run_directory(run.directory, run.identity)
    metadata = environment_metadata(run.config.seed)
    metadata.update(mode=run.mode, total_s=time.perf_counter() - run.start,
                    run_dir=str(run.directory), complete=not missing, not_run=missing,
                    executor=run.config.executor_options.describe())
    markdown = write_markdown(results, metadata, run.directory)
    html_path = write_html(results, metadata, run.directory)
    write_atomic(run.directory / "run.json", json.dumps(
        {"metadata": metadata,
         "studies": [{"name": r.name, "passed": r.passed, "elapsed_s": r.elapsed_s}
                     for r in results]}, indent=2))
    return metadata, markdown, html_path


def _point_latest(run: _Run) -> Path | None:
    """The marker removed, then ``latest`` switched (ResultsWriteError if the directory is no
    longer the run's); None, with a warning, if the link cannot be made."""
    try:
        return mark_complete(run.directory, run.identity)
    except OSError as error:  # e.g. an old results/latest directory, or no symlinks here
        _log.warning("run complete, but %s/latest could not point at it: %s",
                     run.directory.parent, error)
        return None


def _update_readme(results: list[StudyResult], metadata: dict, failed: list[str]) -> None:
    if failed:
        print(f"README.md not updated: {', '.join(failed)} failed", file=sys.stderr)
    elif update_readme(README, results, metadata):
        _log.info("README results block updated from this run")
    else:
        print(f"README.md not updated: {README} has no results block", file=sys.stderr)


if __name__ == "__main__":
    raise SystemExit(main())
