"""The main job: ``python -m studies`` runs every study and writes results/ with the report.

Chapters run at full size unless ``--quick``; benchmarks always run in their
quick mode here (``python -m studies.bench_<name>`` runs one at full size).
Exits non-zero if any study fails one of its own checks.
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
from studies.common import (
    StudyResult,
    add_common_arguments,
    config_from_arguments,
    environment_metadata,
    run_study,
)
from studies.report import update_readme, write_html, write_markdown

README = Path(__file__).resolve().parents[1] / "README.md"

_log = logging.getLogger("studies")


def _parse(argv: Sequence[str] | None) -> argparse.Namespace:
    names = [name for name, _ in STUDIES]
    parser = argparse.ArgumentParser(
        prog="python -m studies",
        description="Run every study of the paper (and beyond) and write the report.",
    )
    add_common_arguments(parser)
    parser.add_argument(
        "--only", action="append", default=[], metavar="NAME",
        help=f"run only these studies (repeat or comma-separate); one of: {', '.join(names)}",
    )
    parser.add_argument("--list", action="store_true", help="list the studies and exit")
    args = parser.parse_args(argv)
    selected = [n.strip() for item in args.only for n in item.split(",") if n.strip()]
    unknown = [n for n in selected if n not in names]
    if unknown:
        parser.error(f"unknown study {', '.join(unknown)}; choose from: {', '.join(names)}")
    args.selected = selected or names
    return args


def main(argv: Sequence[str] | None = None) -> int:
    args = _parse(argv)
    if args.list:
        for name, module in STUDIES:
            print(f"{name:20s} {module}")
        return 0
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    config = config_from_arguments(args)
    config.out_dir.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    results: list[StudyResult] = []
    for name, module_name in STUDIES:
        if name not in args.selected:
            continue
        module = importlib.import_module(module_name)
        study_config = replace(config, quick=True) if name.startswith("bench_") else config
        _log.info("running %s", name)
        results.append(run_study(name, module.run, study_config))
        _log.info("%s %s in %.1f s", name, "passed" if results[-1].passed else "FAILED",
                  results[-1].elapsed_s)
    metadata = environment_metadata(config.seed)
    metadata["mode"] = "quick" if config.quick else "full"
    metadata["total_s"] = time.perf_counter() - start
    (config.out_dir / "run.json").write_text(json.dumps(
        {"metadata": metadata,
         "studies": [{"name": r.name, "passed": r.passed, "elapsed_s": r.elapsed_s}
                     for r in results]}, indent=2))
    markdown = write_markdown(results, metadata, config.out_dir)
    html_path = write_html(results, metadata, config.out_dir)
    failed = [r.name for r in results if not r.passed]
    complete = not config.quick and not failed and len(results) == len(STUDIES)
    if complete and README.exists() and update_readme(README, results, metadata):
        _log.info("README results table updated from this run")
    print(f"report: {markdown} and {html_path} ({metadata['total_s']:.1f} s)")
    if failed:
        print(f"FAILED studies: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
