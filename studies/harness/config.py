"""A study's configuration: where it writes, its seed, quick or full sizes, progress, executor."""

from __future__ import annotations

from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from systems.executors import ExecutorOptions
from systems.progress import ProgressCallback

DEFAULT_SEED = 20261213
DEFAULT_OUT = Path("results")
USAGE_EXIT = 2
"""Exit status of bad options, and of an executor that cannot start (nothing is run)."""
SEED_LIMIT = 2**63
"""Seeds are integers in [0, 2^63): numpy's Generator refuses negative seeds."""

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
        None: each runner's own local process pool. Studies pass it to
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
