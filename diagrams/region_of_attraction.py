"""Sampled estimate of the region of attraction along a reference (beyond the paper).

For each start time t' the estimate is the largest radius r such that all N
initial states x_ref(t') + r d_k converge (the judge's success), found by
bisection on r. The N unit offsets d_k (uniform in the unit ball or box) are
drawn once per t' and only scaled during the bisection (common random
numbers), so success is tested on the same directions at every radius.

This is a sampled estimate, not a certificate: a radius is accepted when N
samples converge, so the true inscribed region can be smaller. All start
times of one bisection step run in one Monte-Carlo call, over its workers.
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
    centres = reference.x(starts).T
    accepted = np.zeros(starts.size)
    rejected = np.full(starts.size, np.inf)
    trial = np.full(starts.size, options.radius_upper)
    runs, wall = 0, 0.0
    for step in range(options.bisection_steps + 1):
        samples = MonteCarloSamples(
            initial_states=(centres[:, None, :] + trial[:, None, None] * directions)
            .reshape(-1, n),
            start_times=np.repeat(starts, count),
            end_times=np.full(starts.size * count, reference.t_f + options.settle_time),
            seeds=seeds.reshape(-1),
        )
        result = run_monte_carlo(factory, judge, samples, monte_carlo, executor=executor)
        runs += len(samples)
        wall += result.wall_s
        all_converged = result.success.reshape(starts.size, count).all(axis=1)
        accepted = np.where(all_converged, trial, accepted)
        rejected = np.where(all_converged, rejected, np.minimum(rejected, trial))
        if np.isinf(rejected).all():
            break  # every start time converges at radius_upper
        upper = np.where(np.isinf(rejected), options.radius_upper, rejected)
        trial = 0.5 * (accepted + upper)
        if progress is not None:
            progress(label, step + 1, options.bisection_steps + 1)
    if progress is not None:
        progress(label, options.bisection_steps + 1, options.bisection_steps + 1)
    return RadiusEstimates(start_times=starts, radii=accepted, rejected=rejected, runs=runs,
                           wall_s=wall)
