"""What one closed-loop run produces and how it is judged: shared by the builders and the runner.

``diagrams.closed_loop`` and ``diagrams.abcd_loop`` define judges that read a
:class:`RunRecord` and return a :class:`Verdict`; ``diagrams.monte_carlo``
produces the records. Keeping these types here lets each side import them
without importing the other.

Every sample of a Monte-Carlo batch ends with one of three verdicts:

- ``"success"``: the run finished and the judge accepted it;
- ``"failure"``: the judge rejected it (or the run was stopped because its
  state left the batch's state bound, a diverged run);
- ``"error"``: no trustworthy verdict exists, and a :class:`SampleError` says
  why (the simulator or the judge raised, the run exceeded its wall-clock
  budget, its worker process died twice, the batch was interrupted).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol

import numpy as np

STATE_SIGNAL = "state"
INPUT_SIGNAL = "input"
TRACKING_ERROR_SIGNAL = "tracking_error"
"""Names of the logged signals in ``RunRecord.signals`` (diagrams/closed_loop.py logs them)."""

SUCCESS = "success"
FAILURE = "failure"
ERROR = "error"
VERDICTS = (SUCCESS, FAILURE, ERROR)
VERDICT_DTYPE = "<U7"
"""numpy dtype of verdict arrays (fits the longest verdict)."""

# Where a sample's error arose (SampleError.stage).
STAGE_SIMULATE = "simulate"
STAGE_JUDGE = "judge"
STAGE_BUDGET = "budget"
STAGE_WORKER = "worker"
STAGE_INTERRUPTED = "interrupted"
STAGES = (STAGE_SIMULATE, STAGE_JUDGE, STAGE_BUDGET, STAGE_WORKER, STAGE_INTERRUPTED)


@dataclass(frozen=True)
class LoggedSignal:
    """A per-step log: times (K,), values (dim, K)."""

    times: np.ndarray
    values: np.ndarray


@dataclass(frozen=True, eq=False)
class RunRecord:
    """One simulated run as the judge sees it.

    ``failure`` is empty for a run that reached its end time; otherwise it says
    why the run stopped early (the simulator's error, or the run budget), and
    ``end_time`` is where it stopped. The run then cannot be a success.
    """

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


@dataclass(frozen=True)
class SampleError:
    """Why sample ``index`` (drawn with ``seed``) has verdict "error".

    Attributes
    ----------
    index, seed : int
    stage : str
        One of :data:`STAGES`: "simulate" (the simulator raised), "judge" (the
        judge raised, also a ``KeyboardInterrupt`` of its own, broke its
        contract, or was still going at the run's kill time, timed from the
        judge's start), "budget" (the run exceeded its wall-clock budget),
        "worker" (the worker process running it died, also on the retry),
        "interrupted" (Ctrl-C before the sample finished).
    exception_type : str
        The exception's class name, e.g. "RuntimeError", "SystemExit".
    message : str
        Its message (first line), or what the runner observed.
    """

    index: int
    seed: int
    stage: str
    exception_type: str
    message: str

    def describe(self) -> str:
        return f"sample {self.index} (seed {self.seed}), {self.stage}: " \
               f"{self.exception_type}: {self.message}"


class Judge(Protocol):
    metric_names: tuple[str, ...]

    def __call__(self, record: RunRecord) -> Verdict: ...
