"""Interval bounds of sin/cos/exp used in growth bounds, against dense sampling."""

import numpy as np
import pytest

from systems.plants.interval import max_abs_cos, max_abs_sin, max_cos, max_exp


@pytest.mark.parametrize("function, reference", [
    (max_abs_cos, lambda s: np.abs(np.cos(s))),
    (max_abs_sin, lambda s: np.abs(np.sin(s))),
    (max_cos, np.cos),
    (max_exp, np.exp),
])
def test_interval_maxima_match_dense_sampling(function, reference):
    rng = np.random.default_rng(0)
    for _ in range(200):
        lo = rng.uniform(-7, 7)
        hi = lo + rng.uniform(0, 4)
        sampled = reference(np.linspace(lo, hi, 20001)).max()
        assert function(lo, hi) >= sampled - 1e-12
        assert function(lo, hi) <= sampled + 1e-6
