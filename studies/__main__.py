"""The main job: ``python -m studies`` runs every study into a fresh run directory with its report.

Each run writes only under ``--out`` (default ``results/``), into its own new
directory ``<out>/run-<UTC time>/`` (studies/harness/run_directory.py): one
subdirectory per study, ``run.json``, ``report.md`` and ``report.html``.
The directory holds an ``INCOMPLETE`` marker until every study has run; then
``<out>/latest`` points at it. An interrupted run (Ctrl-C) keeps its marker,
reports what it finished, and leaves ``latest`` and every earlier run as they
were. The README's results block is rewritten only with ``--update-readme``,
and only from a complete full run of every study that passed.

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

Exit status: 0 all studies passed, 1 a study failed one of its checks (or
raised), 2 bad options or an executor that cannot start (nothing is run),
130 interrupted.
"""

from __future__ import annotations

import argparse
import importlib
import json
import logging
import sys
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from studies import STUDIES
from studies.harness.cli import add_common_arguments, config_from_arguments, run_study
from studies.harness.config import USAGE_EXIT, StudyConfig
from studies.harness.environment import (
    configure_logging,
    executor_options_from_arguments,
    study_executor,
)
from studies.harness.metadata import environment_metadata
from studies.harness.report import update_readme, write_html, write_markdown
from studies.harness.results import StudyResult
from studies.harness.run_directory import (
    OutDirectoryError,
    check_out_directory,
    create_run_directory,
    mark_complete,
    mark_incomplete,
)
from systems.errors import ExecutorStartError

README = Path(__file__).resolve().parents[1] / "README.md"
INTERRUPTED_EXIT = 130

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
    try:
        with study_executor(config_from_arguments(args)) as config:
            return _run_all(args, config)
    except ExecutorStartError as error:  # raised before any study ran
        print(f"error: {error}", file=sys.stderr)
        return USAGE_EXIT


def _run_all(args: argparse.Namespace, config: StudyConfig) -> int:
    """Every selected study into a fresh run directory, on ``config.executor``."""
    mode = "quick" if config.quick else "full"
    run_dir = create_run_directory(args.out, {"seed": config.seed, "mode": mode,
                                              "studies": args.selected})
    config = replace(config, out_dir=run_dir)
    start = time.perf_counter()
    results: list[StudyResult] = []
    try:
        for name, module_name in STUDIES:
            if name in args.selected:
                results.append(_run_one(name, module_name, config))
    except KeyboardInterrupt:
        missing = [n for n in args.selected if n not in {r.name for r in results}]
        _finish(run_dir, results, config, mode, start, missing)
        mark_incomplete(run_dir, f"interrupted; not run: {', '.join(missing)}")
        print(f"interrupted: {len(results)} of {len(args.selected)} studies finished; the "
              f"partial run is {run_dir} (marked INCOMPLETE); earlier runs are unchanged",
              file=sys.stderr)
        return INTERRUPTED_EXIT
    metadata, markdown, html_path = _finish(run_dir, results, config, mode, start, [])
    latest = _point_latest(run_dir)
    failed = [r.name for r in results if not r.passed]
    if args.update_readme:
        _update_readme(results, metadata, failed)
    print("\n".join(summary_lines(results)))
    print(f"report: {markdown} and {html_path} ({metadata['total_s']:.1f} s)"
          + (f"; {latest} points at this run" if latest else ""))
    if failed:
        print(f"FAILED studies: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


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


def _finish(run_dir: Path, results: list[StudyResult], config, mode: str, start: float,
            missing: list[str]) -> tuple[dict, Path, Path]:
    """run.json and the report of what ran; ``missing`` studies make it incomplete."""
    metadata = environment_metadata(config.seed)
    metadata.update(mode=mode, total_s=time.perf_counter() - start, run_dir=str(run_dir),
                    complete=not missing, not_run=missing,
                    executor=config.executor_options.describe())
    (run_dir / "run.json").write_text(json.dumps(
        {"metadata": metadata,
         "studies": [{"name": r.name, "passed": r.passed, "elapsed_s": r.elapsed_s}
                     for r in results]}, indent=2))
    return metadata, write_markdown(results, metadata, run_dir), \
        write_html(results, metadata, run_dir)


def _point_latest(run_dir: Path) -> Path | None:
    try:
        return mark_complete(run_dir)
    except OSError as error:  # e.g. an old results/latest directory, or no symlinks here
        _log.warning("run complete, but %s/latest could not point at it: %s", run_dir.parent,
                     error)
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
