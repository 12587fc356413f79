"""Initial states for Monte-Carlo runs around a reference (paper Sec. 3.4, Figs. 3.3-3.11).

Two regions of radius r around a centre c:

- ``"box"``: c + r (2 U - 1), U uniform in [0, 1]^n, the paper's
  ``X_init = x_ref(0) + csize*(2*rand(1)-1)`` (Appendix A);
- ``"ball"``: uniform in the Euclidean ball |x - c|_2 <= r (direction from
  a normalized Gaussian, radius r V^{1/n}).

The centre is x_ref(t0) (``start_time=None``), x_ref(t') at a given t', or
x_ref(t') with t' uniform in [t0, t_f] for each sample
(``random_start_time=True``, Figs. 3.7 and 3.11). Every run ends at the
same absolute time ``end_time``. All draws come from the caller's Generator,
in a fixed order (start times, offsets, seeds).
"""

from __future__ import annotations

import numpy as np

from diagrams.monte_carlo import MonteCarloSamples
from systems.errors import ParameterError
from systems.trajopt.reference import Reference

REGIONS = ("box", "ball")
_SEED_LIMIT = 2**62


def offsets_in_region(rng: np.random.Generator, count: int, dim: int, radius: float,
                      region: str) -> np.ndarray:
    """``count`` offsets (count, dim) uniform in the box or ball of ``radius`` around 0."""
    if region not in REGIONS:
        raise ParameterError(f"region must be one of {REGIONS}, got {region!r}")
    if not radius >= 0:
        raise ParameterError(f"radius must be >= 0, got {radius}")
    if count < 0:
        raise ParameterError(f"count must be >= 0, got {count}")
    if region == "box":
        return radius * (2.0 * rng.random((count, dim)) - 1.0)
    directions = rng.standard_normal((count, dim))
    norms = np.linalg.norm(directions, axis=1, keepdims=True)
    norms[norms == 0] = 1.0
    radii = radius * rng.random((count, 1)) ** (1.0 / dim)
    return directions / norms * radii


def samples_around_reference(
    reference: Reference,
    radius: float,
    count: int,
    rng: np.random.Generator,
    end_time: float,
    region: str = "box",
    start_time: float | None = None,
    random_start_time: bool = False,
) -> MonteCarloSamples:
    """Initial states around the reference, ending at ``end_time`` (e.g. t_f + 1 s).

    Parameters
    ----------
    reference : Reference
    radius : float
        Half-width of the box or radius of the ball.
    count : int
    rng : numpy Generator
    end_time : float
        Absolute end time of every run; must be >= every start time.
    region : {"box", "ball"}
    start_time : float, optional
        t' in [t0, t_f]; default t0. Ignored if ``random_start_time``.
    random_start_time : bool
        Draw t' uniformly in [t0, t_f] per sample.
    """
    t0, t_f = reference.t0, reference.t_f
    if random_start_time:
        starts = rng.uniform(t0, t_f, size=count)
    else:
        t_start = t0 if start_time is None else float(start_time)
        if not t0 <= t_start <= t_f:
            raise ParameterError(f"start_time must lie in [t0, t_f] = [{t0}, {t_f}], "
                                 f"got {t_start}")
        starts = np.full(count, t_start)
    offsets = offsets_in_region(rng, count, reference.num_states, radius, region)
    seeds = rng.integers(0, _SEED_LIMIT, size=count)
    if count and end_time < np.max(starts):
        raise ParameterError(f"end_time {end_time} precedes a start time; use end_time >= t_f")
    centres = reference.x(starts).T if count else np.zeros((0, reference.num_states))
    return MonteCarloSamples(
        initial_states=centres + offsets,
        start_times=starts,
        end_times=np.full(count, float(end_time)),
        seeds=seeds,
    )
