"""Sampled estimate of the region of attraction along a reference (beyond the paper).

For each start time t' the estimate is the largest radius r such that all N
initial states x_ref(t') + r d_k converge (the judge's success), found by
bisection on r. The N unit offsets d_k (uniform in the unit ball or box) are
drawn once per t' and only scaled during the bisection (common random
numbers), so success is tested on the same directions at every radius.

This is a sampled estimate, not a certificate: a radius is accepted when N
samples converge, so the true inscribed region can be smaller. All start
times of one bisection step run together, over the Monte-Carlo workers, in
two calls: the directions most likely to fail first (those that failed at a
larger radius), then the rest only where those converged (``_Trials``); a
start time's answer is the one all N runs would give.
"""

from __future__ import annotations

from concurrent.futures import Executor
from dataclasses import dataclass

import numpy as np

from diagrams.initial_states import offsets_in_region
from diagrams.monte_carlo import (
    ClosedLoopFactory,
    Judge,
    MonteCarloOptions,
    MonteCarloSamples,
    run_monte_carlo,
)
from systems.errors import ParameterError
from systems.progress import ProgressCallback
from systems.trajopt.reference import Reference
from systems.trajopt.reference_gate import check_reference_quality
from systems.validation import finite_array, instance_of, one_of, positive_integer, positive_real

MAX_BISECTION_STEPS = 40
"""Beyond this the resolution radius_upper / 2^steps is below double precision of the radius."""


@dataclass(frozen=True)
class RegionOfAttractionOptions:
    """Options of :func:`estimate_radii`.

    Attributes
    ----------
    samples_per_trial : int
        N, initial states tested per radius and start time.
    radius_upper : float
        Largest radius tried; a result equal to it means "at least this".
    bisection_steps : int
        Halvings of [0, radius_upper]; the resolution is radius_upper / 2^steps.
    region : {"ball", "box"}
    settle_time : float
        Every run ends at t_f + settle_time (> 0), where the judge decides.
    """

    samples_per_trial: int = 50
    radius_upper: float = 4.0
    bisection_steps: int = 7
    region: str = "ball"
    settle_time: float = 1.0

    def __post_init__(self):
        set_ = object.__setattr__
        name = "RegionOfAttractionOptions"
        set_(self, "samples_per_trial",
             positive_integer(self.samples_per_trial, f"{name}.samples_per_trial"))
        set_(self, "bisection_steps", positive_integer(
            self.bisection_steps, f"{name}.bisection_steps", upper=MAX_BISECTION_STEPS))
        set_(self, "radius_upper", positive_real(self.radius_upper, f"{name}.radius_upper"))
        one_of(self.region, f"{name}.region", ("ball", "box"))
        set_(self, "settle_time", positive_real(self.settle_time, f"{name}.settle_time"))


@dataclass(frozen=True, eq=False)
class RadiusEstimates:
    """Largest all-converging radius per start time.

    Attributes
    ----------
    start_times : ndarray (T,)
    radii : ndarray (T,)
        Accepted radius (0 if even the smallest tried radius failed).
    rejected : ndarray (T,)
        Smallest radius seen to fail (inf if none failed up to radius_upper).
    runs : int
        Closed-loop simulations spent.
    wall_s : float
    """

    start_times: np.ndarray
    radii: np.ndarray
    rejected: np.ndarray
    runs: int
    wall_s: float


def estimate_radii(
    factory: ClosedLoopFactory,
    judge: Judge,
    reference: Reference,
    start_times,
    rng: np.random.Generator,
    options: RegionOfAttractionOptions,
    monte_carlo: MonteCarloOptions,
    progress: ProgressCallback | None = None,
    label: str = "region of attraction",
    executor: Executor | None = None,
    allow_failed_reference: bool = False,
) -> RadiusEstimates:
    """Bisection on r at each start time t' (see module docstring); every trial's runs go to
    ``run_monte_carlo(..., executor=executor)`` (None: its local process pool).

    A reference of quality "failed" is refused (FailedReferenceError) unless
    ``allow_failed_reference``; "acceptable" warns (systems/trajopt/reference_gate.py)."""
    instance_of(reference, "estimate_radii reference", Reference)
    check_reference_quality(reference, "estimate_radii", allow_failed_reference)
    instance_of(options, "estimate_radii options", RegionOfAttractionOptions)
    instance_of(monte_carlo, "estimate_radii monte_carlo", MonteCarloOptions)
    instance_of(rng, "estimate_radii rng", np.random.Generator)
    starts = finite_array(start_times, "estimate_radii start_times").reshape(-1)
    if starts.size == 0:
        raise ParameterError("estimate_radii start_times is empty; give at least one t'")
    if np.any(starts < reference.t0) or np.any(starts > reference.t_f):
        raise ParameterError(f"start_times must lie in [{reference.t0}, {reference.t_f}]")
    count, n = options.samples_per_trial, reference.num_states
    directions = np.stack([offsets_in_region(rng, count, n, 1.0, options.region)
                           for _ in starts])
    seeds = rng.integers(0, 2**62, size=(starts.size, count))
    trials = _Trials(factory, judge, reference, starts, directions, seeds,
                     reference.t_f + options.settle_time, monte_carlo, executor)
    accepted = np.zeros(starts.size)
    rejected = np.full(starts.size, np.inf)
    trial = np.full(starts.size, options.radius_upper)
    for step in range(options.bisection_steps + 1):
        all_converged = trials.all_converge(trial)
        accepted = np.where(all_converged, trial, accepted)
        rejected = np.where(all_converged, rejected, np.minimum(rejected, trial))
        if np.isinf(rejected).all():
            break  # every start time converges at radius_upper
        upper = np.where(np.isinf(rejected), options.radius_upper, rejected)
        trial = 0.5 * (accepted + upper)
        if progress is not None:
            progress(label, step + 1, options.bisection_steps + 1)
    runs, wall = trials.runs, trials.wall_s
    if progress is not None:
        progress(label, options.bisection_steps + 1, options.bisection_steps + 1)
    return RadiusEstimates(start_times=starts, radii=accepted, rejected=rejected, runs=runs,
                           wall_s=wall)


FIRST_PROBES = 8
"""Samples per start time run first at a radius when none of its directions has failed yet."""


class _Trials:
    """"Do all N samples converge at radius r(t')?", for every start time t' at once.

    The answer needs every sample only where it is yes: a start time is rejected by its first
    failing sample. So each trial runs in two Monte-Carlo calls: first, per start time, the
    directions that failed at an earlier (larger) radius, or the first ``FIRST_PROBES`` if none
    has; then the other directions of only those start times where all of the first converged.
    Each sample keeps its direction and seed, so the decisions are those of running all N.
    """

    def __init__(self, factory, judge, reference, starts, directions, seeds, end_time,
                 monte_carlo, executor):
        self.factory, self.judge, self.monte_carlo = factory, judge, monte_carlo
        self.executor, self.end_time = executor, end_time
        self.starts, self.directions, self.seeds = starts, directions, seeds
        self.centres = reference.x(starts).T
        self.failed_before = np.zeros(seeds.shape, dtype=bool)
        self.runs, self.wall_s = 0, 0.0

    def all_converge(self, radius: np.ndarray) -> np.ndarray:
        """(T,) bool: every direction of start time i converges from radius[i]."""
        first = self.failed_before.copy()
        first[~first.any(axis=1), :FIRST_PROBES] = True
        converged = np.ones(self.starts.size, dtype=bool)
        for chosen in (first, ~first):
            chosen = chosen & converged[:, None]
            group, k = np.nonzero(chosen)
            if group.size == 0:
                continue
            success = self._run(group, k, radius)
            self.failed_before[group[~success], k[~success]] = True
            converged &= np.bincount(group[~success], minlength=self.starts.size) == 0
        return converged

    def _run(self, group: np.ndarray, k: np.ndarray, radius: np.ndarray) -> np.ndarray:
        samples = MonteCarloSamples(
            initial_states=self.centres[group] + radius[group, None] * self.directions[group, k],
            start_times=self.starts[group],
            end_times=np.full(group.size, self.end_time),
            seeds=self.seeds[group, k],
        )
        result = run_monte_carlo(self.factory, self.judge, samples, self.monte_carlo,
                                 executor=self.executor)
        self.runs += group.size
        self.wall_s += result.wall_s
        return np.asarray(result.success, dtype=bool)

