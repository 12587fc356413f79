"""What every study shares: its configuration, its result, progress, metadata, command line.

A study is a module with ``run(config: StudyConfig) -> StudyResult`` and
``main(argv=None) -> int`` (``return study_main(NAME, TITLE, run, argv)``).
``run`` writes figures and data under ``config.out_dir / NAME`` and returns
tables and checks; ``python -m studies`` collects them into the report.
A failed check makes the run exit non-zero. ``StudyResult.animations`` holds
the study's Meshcat replays (``diagrams.animation.animate_runs``), which the
report links; tables format their numbers and headers through
studies/formatting.py.

Parallel work goes to ``config.executor`` (``run_monte_carlo(...,
executor=config.executor)``): None runs each engine's own local process
pool; ``--executor dask`` (a LocalCluster) or ``--scheduler ADDRESS`` (an
existing Dask cluster) make :func:`study_executor` open a Dask executor
(systems/executors.py) for the run, once for all studies of the main job.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from studies.console import TqdmProgress
from studies.environment import (  # noqa: F401 (re-exported)
    configure_logging,
    executor_options_from_arguments,
    study_executor,
)
from studies.formatting import (  # noqa: F401 (format_cell re-exported)
    SIGNIFICANT_FIGURES,
    column_header,
    format_cell,
)
from systems.errors import ExecutorStartError
from systems.executors import EXECUTOR_KINDS, ExecutorOptions

DEFAULT_SEED = 20261213
DEFAULT_OUT = Path("results")
USAGE_EXIT = 2
"""Exit status of bad options, and of an executor that cannot start (nothing is run)."""
SEED_LIMIT = 2**63
"""Seeds are integers in [0, 2^63): numpy's Generator refuses negative seeds."""

ProgressCallback = Callable[[str, int, int], None]
"""progress(label, done, total): library code calls it on long work; studies draw a bar."""


@dataclass(frozen=True)
class StudyConfig:
    """Options shared by every study.

    Attributes
    ----------
    out_dir : Path
        Root of the results; a study writes under ``out_dir / name``.
    seed : int
        Seed of every numpy Generator the study makes.
    quick : bool
        Small sizes (what the tests run); the full sizes reproduce the paper.
    progress : callable, optional
        ``progress(label, done, total)``; None disables progress output.
    executor_options : ExecutorOptions
        Where parallel work runs (``--executor``, ``--scheduler``).
    executor : concurrent.futures.Executor, optional
        The executor opened for ``executor_options`` (:func:`study_executor`);
        None: each engine's own local process pool. Studies pass it to
        ``run_monte_carlo`` and to the abstraction (``abstract_plant(..., executor=)``).
    """

    out_dir: Path = DEFAULT_OUT
    seed: int = DEFAULT_SEED
    quick: bool = False
    progress: ProgressCallback | None = None
    executor_options: ExecutorOptions = ExecutorOptions()
    executor: Executor | None = None

    def study_dir(self, name: str) -> Path:
        path = Path(self.out_dir) / name
        path.mkdir(parents=True, exist_ok=True)
        return path

    def rng(self, stream: int = 0) -> np.random.Generator:
        """A Generator seeded by (seed, stream): independent streams for independent draws."""
        return np.random.default_rng([self.seed, stream])

    def report(self, label: str, done: int, total: int) -> None:
        if self.progress is not None:
            self.progress(label, done, total)


@dataclass
class Table:
    """A result table; ``rows`` hold numbers or strings, formatted on output.

    Numbers are written with ``SIGNIFICANT_FIGURES`` (3) significant figures,
    or ``significant[column]`` for a column that needs more (e.g. a value set
    beside a paper's 4-decimal one); headers carry their unit in brackets,
    ``"solve [ms]"``, and a header with its unit as the last word ("wall s")
    is shown that way (studies/formatting.py). ``to_records`` keeps the raw
    values and the column names as written.
    """

    title: str
    columns: list[str]
    rows: list[list]
    note: str = ""
    significant: dict[str, int] = field(default_factory=dict)

    def headers(self) -> list[str]:
        """The column names as shown, with their units in brackets."""
        return [column_header(c) for c in self.columns]

    def formatted_rows(self) -> list[list[str]]:
        """Every cell as shown in the report."""
        figures = [self.significant.get(c, SIGNIFICANT_FIGURES) for c in self.columns]
        return [[format_cell(v, figures[k] if k < len(figures) else SIGNIFICANT_FIGURES)
                 for k, v in enumerate(row)] for row in self.rows]

    def to_markdown(self) -> str:
        lines = [f"**{self.title}**", ""]
        lines.append("| " + " | ".join(self.headers()) + " |")
        lines.append("|" + "---|" * len(self.columns))
        for row in self.formatted_rows():
            # a "|" inside a cell (e.g. "|w| <= 0.01") would split it into columns
            lines.append("| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |")
        if self.note:
            lines += ["", self.note]
        return "\n".join(lines)

    def to_records(self) -> list[dict]:
        return [dict(zip(self.columns, row, strict=True)) for row in self.rows]


@dataclass
class Check:
    """A study's own acceptance check; a failed one fails the run."""

    name: str
    passed: bool
    detail: str = ""


@dataclass
class StudyResult:
    name: str
    title: str
    tables: list[Table] = field(default_factory=list)
    figures: list[tuple[Path, str]] = field(default_factory=list)  # (path, caption)
    animations: list = field(default_factory=list)
    """``diagrams.animation.Animation`` records (path, caption, frames): Meshcat replays of
    the study's closed loops, linked (not embedded) by the report."""
    checks: list[Check] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    elapsed_s: float = float("nan")
    headline: list[list] = field(default_factory=list)
    """Rows [experiment, quantity, paper, ours, ours/paper] for the README's results table."""

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)

    def compare(self, experiment: str, quantity: str, paper, ours) -> None:
        """Add a headline row setting the paper's value beside ours (ratio if both numeric)."""
        ratio = float("nan")
        if isinstance(paper, int | float) and isinstance(ours, int | float) and paper:
            ratio = float(ours) / float(paper)
        self.headline.append([experiment, quantity, paper, ours, ratio])

    def check(self, name: str, passed: bool, detail: str = "") -> bool:
        self.checks.append(Check(name, bool(passed), detail))
        if not passed:
            logging.getLogger(f"studies.{self.name}").error("check failed: %s %s", name, detail)
        return bool(passed)


def environment_metadata(seed: int) -> dict:
    """Seed, package versions and machine, recorded in every study's output."""
    from importlib.metadata import PackageNotFoundError, version

    versions = {"python": platform.python_version()}
    for package in ("drake", "numpy", "matplotlib"):
        try:
            versions[package] = version(package)
        except PackageNotFoundError:
            versions[package] = "not installed"
    try:
        pages = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        memory_gb = round(pages / 2**30, 1)
    except (ValueError, OSError, AttributeError):
        memory_gb = None
    machine = {
        "platform": platform.platform(),
        "processor": _cpu_model(),
        "cpus": os.cpu_count(),
        "memory_gb": memory_gb,
    }
    return {
        "seed": int(seed),
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "versions": versions,
        "machine": machine,
    }


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _status_mb(field: str) -> float | None:
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith(field):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return None


def peak_rss_mb() -> float:
    """Peak resident memory of this process so far, in MB.

    Reads VmHWM (the high-water mark of this address space, reset by exec) from
    /proc/self/status. ru_maxrss is not used on Linux: it survives fork + exec,
    so a benchmark child started by a large parent would report the parent's size.
    """
    peak = _status_mb("VmHWM:")
    if peak is not None:
        return peak
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def resident_mb() -> float:
    """Resident memory of this process now, in MB (VmRSS; nan where /proc is missing).

    The benchmarks read it once the interpreter, Drake and the compiled kernels are
    loaded, so that a peak can be set beside what the process held before the work.
    """
    now = _status_mb("VmRSS:")
    return float("nan") if now is None else now


def seed_argument(text: str) -> int:
    """``--seed``: an integer in [0, 2^63) (argparse turns the error into exit status 2)."""
    try:
        seed = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if not 0 <= seed < SEED_LIMIT:
        raise argparse.ArgumentTypeError(f"must lie in [0, 2^63), got {seed}")
    return seed


def add_common_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true", help="small sizes (what the tests run)")
    parser.add_argument("--seed", type=seed_argument, default=DEFAULT_SEED,
                        help=f"seed of every draw, an integer in [0, 2^63) (default "
                        f"{DEFAULT_SEED})")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="results directory")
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


def write_study_outputs(result: StudyResult, config: StudyConfig) -> Path:
    """results/<name>/summary.json and summary.md for one study."""
    directory = config.study_dir(result.name)
    summary = {
        "name": result.name,
        "title": result.title,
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
    (directory / "summary.json").write_text(json.dumps(summary, indent=2, default=_json_default))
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
    main-job run still run and the report says what broke. A study whose
    closed loops are replayed from what it saved gets its animations here
    (studies/animations.py).
    """
    from studies.animations import report_animations

    start = time.perf_counter()
    try:
        with study_executor(config) as running:
            result = run(running)
        report_animations(name, result, running)
    except Exception as error:
        logging.getLogger(f"studies.{name}").error("study %s raised:\n%s", name,
                                                   traceback.format_exc())
        result = StudyResult(name, title or name)
        result.check("ran to the end without an exception", False,
                     f"{type(error).__name__}: {error}")
    result.elapsed_s = time.perf_counter() - start
    write_study_outputs(result, config)
    return result


def study_main(name: str, title: str, run: Callable[[StudyConfig], StudyResult],
               argv: Sequence[str] | None = None) -> int:
    """Command line of one study: ``python -m studies.<name> [--quick] [--seed S] [--out DIR]``."""
    from studies.run_directory import OutDirectoryError, check_out_directory

    parser = argparse.ArgumentParser(prog=f"python -m studies.{name}", description=title)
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
    for table in result.tables:
        print(table.to_markdown(), end="\n\n")
    for check in result.checks:
        print(f"[{'PASS' if check.passed else 'FAIL'}] {check.name} {check.detail}")
    print(f"{name}: {'passed' if result.passed else 'FAILED'} in {result.elapsed_s:.1f} s")
    return 0 if result.passed else 1
