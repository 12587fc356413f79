"""What a Monte-Carlo batch returns: per-sample verdicts, metrics and errors, and its timing."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from diagrams.monte_carlo.inputs import MonteCarloSamples
from diagrams.monte_carlo.records import SUCCESS, RunRecord, SampleError
from systems.errors import ParameterError

BOUND_METRICS = ("fraction_over_bound", "max_bound_excess")
"""Metrics a judge reports for input-bound excess (TrackingJudge does)."""


@dataclass(frozen=True)
class InputBoundSummary:
    """How often, and by how much, the applied input left the plant's input box.

    Attributes
    ----------
    runs : int
        Runs whose input was logged.
    runs_over_bound : int
        Runs with at least one logged step outside the box.
    max_excess : float
        Largest max(u - u_upper, u_lower - u) over every step of every run.
    mean_fraction_of_steps : float
        Mean over those runs of the fraction of their steps outside the box.
    """

    runs: int
    runs_over_bound: int
    max_excess: float
    mean_fraction_of_steps: float

    @property
    def fraction_of_runs(self) -> float:
        return self.runs_over_bound / self.runs if self.runs else float("nan")

    def describe(self) -> str:
        return (f"input outside the plant's box in {self.runs_over_bound} of {self.runs} runs "
                f"(max excess {self.max_excess:.3g}, {self.mean_fraction_of_steps:.1%} of their "
                "steps on average)")


@dataclass(frozen=True, eq=False)
class MonteCarloResult:
    """Per-sample outcomes (arrays indexed like the samples) and timing.

    Attributes
    ----------
    verdicts : ndarray (N,) of str
        "success", "failure" or "error" (records.py).
    metrics : ndarray (N, len(metric_names))
        The judge's metrics; NaN where the judge did not run.
    final_states : ndarray (N, n)
    failures : tuple of str
        Per sample: "" for a run that finished, else why it stopped or erred.
    errors : tuple of SampleError
        One per "error" verdict, by index.
    trajectories : tuple of RunRecord
        The first ``keep_trajectories`` runs.
    workers : int
        Worker processes that ran (after clamping to the CPU count), the Dask
        cluster's workers at the start with a DaskExecutor, or 0 with another
        executor.
    backend : str
        What ran the chunks: "process pool (<start method>)", the
        DaskExecutor's description (e.g. "dask LocalCluster (2 workers x 1
        thread)") or the executor's class name.
    wall_s, simulation_s : float
        Seconds of wall clock for the whole call, and summed over the chunks'
        own runs (in the workers).
    interrupted : bool
        Ctrl-C stopped the batch; the samples not finished have verdict
        "error", stage "interrupted".
    """

    samples: MonteCarloSamples
    metric_names: tuple[str, ...]
    verdicts: np.ndarray
    metrics: np.ndarray
    final_states: np.ndarray
    failures: tuple[str, ...]
    errors: tuple[SampleError, ...]
    trajectories: tuple[RunRecord, ...]
    wall_s: float
    simulation_s: float
    workers: int
    backend: str
    interrupted: bool = False

    @property
    def success(self) -> np.ndarray:
        return self.verdicts == SUCCESS

    @property
    def num_runs(self) -> int:
        return int(self.verdicts.size)

    @property
    def num_errors(self) -> int:
        return len(self.errors)

    @property
    def success_rate(self) -> float:
        """Successes over all samples (an error counts as no success)."""
        if not self.num_runs:
            raise ParameterError("MonteCarloResult has no runs; a success rate is undefined")
        return float(np.mean(self.success))

    @property
    def error_rate(self) -> float:
        return self.num_errors / self.num_runs if self.num_runs else float("nan")

    @property
    def ms_per_run(self) -> float:
        return 1e3 * self.wall_s / max(self.num_runs, 1)

    def metric(self, name: str) -> np.ndarray:
        if name not in self.metric_names:
            raise ParameterError(f"unknown metric {name!r}; metrics are {self.metric_names}")
        return self.metrics[:, self.metric_names.index(name)]

    def input_bound_summary(self) -> InputBoundSummary | None:
        """Input-bound excess over the runs (None if the judge does not report it)."""
        if not all(name in self.metric_names for name in BOUND_METRICS):
            return None
        fraction, excess = (self.metric(name) for name in BOUND_METRICS)
        logged = np.isfinite(fraction)
        over = logged & (fraction > 0)
        return InputBoundSummary(
            runs=int(np.count_nonzero(logged)), runs_over_bound=int(np.count_nonzero(over)),
            max_excess=float(np.max(excess[logged])) if logged.any() else float("nan"),
            mean_fraction_of_steps=float(np.mean(fraction[over])) if over.any() else 0.0)
