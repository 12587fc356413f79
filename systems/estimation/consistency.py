"""Filter consistency: the normalized estimation error squared (NEES) and its chi-square band.

For N independent runs with estimation errors e_i(t) = x_i(t) - x̂_i(t) and the filter's
predicted covariance P(t), the NEES of one run is eps_i(t) = e_i^T P^{-1} e_i. If the
filter is consistent (its errors are zero-mean Gaussian with covariance P), each eps_i is
chi-square with n degrees of freedom, and N times the average NEES,
N eps_bar(t) = sum_i eps_i(t), is chi-square with N n degrees of freedom (Bar-Shalom,
Li and Kirubarajan, *Estimation with Applications to Tracking and Navigation*, Sec. 5.4).
The two-sided band of probability 1 - alpha for eps_bar is

.. math::

    [\\chi^2_{Nn}(\\alpha/2) / N, \\; \\chi^2_{Nn}(1 - \\alpha/2) / N].

A filter that is merely stable but overconfident (P too small) lies above the band; one
that is pessimistic lies below.
"""

from __future__ import annotations

from dataclasses import dataclass
from statistics import NormalDist

import numpy as np

from systems.errors import DimensionError
from systems.validation import real


@dataclass(frozen=True)
class NeesBand:
    """The average NEES at each time and its chi-square band.

    Attributes
    ----------
    times : ndarray (K,)
    average : ndarray (K,)
        eps_bar(t_k) over the runs.
    lower, upper : float
        The band of probability ``probability`` for eps_bar (module docstring).
    runs, dimension : int
    probability : float
    """

    times: np.ndarray
    average: np.ndarray
    lower: float
    upper: float
    runs: int
    dimension: int
    probability: float

    @property
    def inside(self) -> np.ndarray:
        """Per time: is eps_bar inside the band."""
        return (self.average >= self.lower) & (self.average <= self.upper)

    @property
    def fraction_inside(self) -> float:
        """Fraction of the times with eps_bar inside the band (about ``probability`` when
        consistent)."""
        return float(np.mean(self.inside))


def nees(errors, covariances) -> np.ndarray:
    """eps[i, k] = e[i, :, k]^T P_k^{-1} e[i, :, k].

    Parameters
    ----------
    errors : array_like (N, n, K)
        Estimation errors of N runs at K times.
    covariances : array_like (K, n, n)
        The predicted covariance at those times (positive definite).
    """
    errors = np.asarray(errors, dtype=float)
    covariances = np.asarray(covariances, dtype=float)
    if errors.ndim != 3 or covariances.shape != (errors.shape[2], errors.shape[1],
                                                 errors.shape[1]):
        raise DimensionError(f"nees: errors must be (N, n, K) and covariances (K, n, n), got "
                             f"{errors.shape} and {covariances.shape}")
    solved = np.linalg.solve(covariances[None], np.moveaxis(errors, 2, 1)[..., None])[..., 0]
    return np.einsum("ikn,ink->ik", solved, errors)


def chi_square_quantile(probability: float, dof: int) -> float:
    """The chi-square quantile by Wilson and Hilferty's cube-root normal approximation,
    k (1 - 2 / (9 k) + z_p sqrt(2 / (9 k)))^3 (relative error below 1e-3 from k = 30 at
    the 2.5 % and 97.5 % points)."""
    z = NormalDist().inv_cdf(probability)
    c = 2.0 / (9.0 * dof)
    return float(dof * (1.0 - c + z * np.sqrt(c)) ** 3)


def nees_band(times, errors, covariances, probability: float = 0.95) -> NeesBand:
    """The average NEES over runs at each time, with its chi-square band (module docstring)."""
    probability = real(probability, "nees_band probability", lower=0.0, upper=1.0)
    eps = nees(errors, covariances)
    runs, dimension = eps.shape[0], np.asarray(errors).shape[1]
    alpha = 1.0 - probability
    lower = chi_square_quantile(alpha / 2, runs * dimension) / runs
    upper = chi_square_quantile(1.0 - alpha / 2, runs * dimension) / runs
    return NeesBand(times=np.asarray(times, dtype=float), average=eps.mean(axis=0), lower=lower,
                    upper=upper, runs=int(runs), dimension=int(dimension),
                    probability=probability)
