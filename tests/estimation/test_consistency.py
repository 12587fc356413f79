"""The NEES and its chi-square band, on synthetic Gaussian errors of a known covariance."""

import numpy as np
import pytest

from systems.errors import DimensionError
from systems.estimation import nees, nees_band
from systems.estimation.consistency import chi_square_quantile


def test_chi_square_quantiles_match_the_tables():
    # Tabulated: chi2_60(0.025) = 40.482, chi2_60(0.975) = 83.298, chi2_100(0.975) = 129.561.
    assert chi_square_quantile(0.025, 60) == pytest.approx(40.482, rel=1e-3)
    assert chi_square_quantile(0.975, 60) == pytest.approx(83.298, rel=1e-3)
    assert chi_square_quantile(0.975, 100) == pytest.approx(129.561, rel=1e-3)


def test_consistent_errors_lie_in_the_band_and_overconfident_ones_do_not():
    rng = np.random.default_rng(3)
    runs, n, times = 40, 3, 50
    P = np.array([[2.0, 0.3, 0.0], [0.3, 1.0, 0.1], [0.0, 0.1, 0.5]])
    root = np.linalg.cholesky(P)
    errors = np.einsum("ij,rjk->rik", root, rng.standard_normal((runs, n, times)))
    covariances = np.repeat(P[None], times, axis=0)
    band = nees_band(np.arange(times), errors, covariances)
    assert band.fraction_inside >= 0.85
    assert np.mean(band.average) == pytest.approx(n, rel=0.1)
    assert nees_band(np.arange(times), errors, covariances / 2.0).fraction_inside <= 0.05
    assert nees_band(np.arange(times), errors, covariances * 2.0).fraction_inside <= 0.05


def test_nees_of_one_error_and_shapes():
    assert nees(np.array([[[1.0], [2.0]]]), np.array([np.diag([1.0, 4.0])]))[0, 0] == 2.0
    with pytest.raises(DimensionError):
        nees(np.zeros((2, 2, 3)), np.zeros((2, 2, 2)))
