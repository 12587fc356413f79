"""Initial states for Monte-Carlo runs around a reference (paper Sec. 3.4, Figs. 3.3-3.11).

Two regions of radius r around a centre c, where r is one number or one per
state (a cart-pole's position and angle have different scales):

- ``"box"``: c + r * (2 U - 1), U uniform in [0, 1]^n, the paper's
  ``X_init = x_ref(0) + csize*(2*rand(1)-1)`` (Appendix A), a box of
  half-widths r_i;
- ``"ball"``: c + r * d, d uniform in the unit Euclidean ball (direction from
  a normalized Gaussian, radius V^{1/n}): uniform in the ball |x - c|_2 <= r
  for one radius, in the axis-aligned ellipsoid sum_i ((x_i - c_i) / r_i)^2 <= 1
  for one per state.

The centre is x_ref(t0) (``start_time=None``), x_ref(t') at a given t', or
x_ref(t') with t' uniform in [t0, t_f] for each sample
(``random_start_time=True``, Figs. 3.7 and 3.11). Every run ends at the
same absolute time ``end_time``. All draws come from the caller's Generator,
in a fixed order (start times, offsets, seeds).
"""

from __future__ import annotations

import numpy as np

from diagrams.monte_carlo.inputs import MonteCarloSamples
from systems.errors import DimensionError, ParameterError, ParameterTypeError
from systems.trajopt.reference import Reference
from systems.validation import (
    finite_array,
    instance_of,
    integer,
    one_of,
    positive_integer,
    real,
)

REGIONS = ("box", "ball")
_SEED_LIMIT = 2**62


def radii(radius, dim: int, name: str = "radius") -> np.ndarray:
    """``radius`` as (dim,) finite values >= 0: one number for every state, or one per state."""
    if isinstance(radius, str | bytes) or np.asarray(radius).dtype.kind in "USO":
        raise ParameterTypeError(f"{name} must be a real number or an array of them, got "
                                 f"{radius!r} ({type(radius).__name__})")
    r = finite_array(radius, name)
    if r.ndim == 0:
        r = np.full(dim, float(r))
    if r.shape != (dim,):
        raise DimensionError(f"{name} must be one number or one per state ({dim}), got shape "
                             f"{r.shape}")
    if np.any(r < 0):
        raise ParameterError(f"{name} must be >= 0, got {r.tolist()}")
    return r


def offsets_in_region(rng: np.random.Generator, count: int, dim: int, radius,
                      region: str) -> np.ndarray:
    """``count`` offsets (count, dim) uniform in the box or ball (ellipsoid) of ``radius``."""
    instance_of(rng, "rng", np.random.Generator)
    one_of(region, "region", REGIONS)
    count = integer(count, "count", lower=0)
    dim = positive_integer(dim, "dim")
    r = radii(radius, dim)
    if region == "box":
        return r * (2.0 * rng.random((count, dim)) - 1.0)
    directions = rng.standard_normal((count, dim))
    norms = np.linalg.norm(directions, axis=1, keepdims=True)
    norms[norms == 0] = 1.0
    lengths = rng.random((count, 1)) ** (1.0 / dim)
    return directions / norms * (r * lengths)


def samples_around_reference(
    reference: Reference,
    radius,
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
    radius : float or array_like (n,)
        Half-width of the box or radius of the ball, one for all states or one per state.
    count : int
        >= 1.
    rng : numpy Generator
    end_time : float
        Absolute end time of every run; must be after every start time.
    region : {"box", "ball"}
    start_time : float, optional
        t' in [t0, t_f]; default t0. Ignored if ``random_start_time``.
    random_start_time : bool
        Draw t' uniformly in [t0, t_f] per sample.
    """
    instance_of(reference, "samples_around_reference reference", Reference)
    instance_of(rng, "samples_around_reference rng", np.random.Generator)
    count = positive_integer(count, "samples_around_reference count")
    end_time = real(end_time, "samples_around_reference end_time")
    r = radii(radius, reference.num_states, "samples_around_reference radius")
    one_of(region, "samples_around_reference region", REGIONS)
    t0, t_f = reference.t0, reference.t_f
    if random_start_time:
        starts = rng.uniform(t0, t_f, size=count)
    else:
        t_start = t0 if start_time is None else real(start_time, "start_time")
        if not t0 <= t_start <= t_f:
            raise ParameterError(f"start_time must lie in [t0, t_f] = [{t0}, {t_f}], "
                                 f"got {t_start}")
        starts = np.full(count, t_start)
    offsets = offsets_in_region(rng, count, reference.num_states, r, region)
    seeds = rng.integers(0, _SEED_LIMIT, size=count)
    if not end_time > np.max(starts):
        raise ParameterError(f"end_time {end_time} is not after every start time (latest "
                             f"{np.max(starts)}); use end_time > t_f = {t_f}")
    return MonteCarloSamples(
        initial_states=reference.x(starts).T + offsets,
        start_times=starts,
        end_times=np.full(count, end_time),
        seeds=seeds,
    )
