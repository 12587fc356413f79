"""What one closed-loop run produces and how it is judged: shared by the builders and the runner.

``diagrams.closed_loop`` and ``diagrams.abcd_loop`` define judges that read a
:class:`RunRecord` and return a :class:`Verdict`; ``diagrams.monte_carlo``
produces the records. Keeping these types here lets each side import them
without importing the other.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class LoggedSignal:
    """A per-step log: times (K,), values (dim, K)."""

    times: np.ndarray
    values: np.ndarray


@dataclass(frozen=True, eq=False)
class RunRecord:
    """One simulated run as the judge sees it."""

    index: int
    start_time: float
    end_time: float
    initial_state: np.ndarray
    final_state: np.ndarray
    signals: Mapping[str, LoggedSignal]
    failure: str = ""


@dataclass(frozen=True)
class Verdict:
    success: bool
    metrics: tuple[float, ...]


class Judge(Protocol):
    metric_names: tuple[str, ...]

    def __call__(self, record: RunRecord) -> Verdict: ...
