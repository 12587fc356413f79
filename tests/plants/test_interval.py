"""Interval arithmetic: every enclosure contains dense samples (many seeds), and is tight."""

import math

import numpy as np
import pytest

from systems.plants import interval as iv
from systems.plants.interval import max_abs_cos, max_abs_sin, max_cos, max_exp

SEEDS = range(40)
SAMPLES = 4001
TIGHT = 1e-12  # outward rounding adds a few ulps (relative) to an exact range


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


UNARY = {
    # name: (enclosure, numpy function, interval generator (rng) -> (lo, hi))
    "sin": (iv.sin, np.sin, lambda r: _random(r, -8, 8, 5)),
    "cos": (iv.cos, np.cos, lambda r: _random(r, -8, 8, 5)),
    "tan": (iv.tan, np.tan, lambda r: _random(r, -1.4, 1.4, 1.2)),
    "exp": (iv.exp, np.exp, lambda r: _random(r, -5, 5, 3)),
    "log": (iv.log, np.log, lambda r: _random(r, 0.01, 10, 5)),
    "sqrt": (iv.sqrt, np.sqrt, lambda r: _random(r, 0.0, 10, 5)),
    "atan": (iv.atan, np.arctan, lambda r: _random(r, -10, 10, 8)),
    "tanh": (iv.tanh, np.tanh, lambda r: _random(r, -4, 4, 3)),
    "sinh": (iv.sinh, np.sinh, lambda r: _random(r, -4, 4, 3)),
    "cosh": (iv.cosh, np.cosh, lambda r: _random(r, -4, 4, 3)),
    "asin": (iv.asin, np.arcsin, lambda r: _random(r, -1, 1, 1)),
    "acos": (iv.acos, np.arccos, lambda r: _random(r, -1, 1, 1)),
    "abs": (iv.absolute, np.abs, lambda r: _random(r, -3, 3, 3)),
    "square": (lambda a: iv.power_integer(a, 2), np.square, lambda r: _random(r, -3, 3, 3)),
    "cube": (lambda a: iv.power_integer(a, 3), lambda s: s**3, lambda r: _random(r, -3, 3, 3)),
    "inverse square": (lambda a: iv.power_integer(a, -2), lambda s: s**-2.0,
                       lambda r: _random(r, 0.2, 3, 2)),
    "power 2.5": (lambda a: iv.power_real(a, 2.5), lambda s: s**2.5,
                  lambda r: _random(r, 0, 3, 2)),
    "power -0.5": (lambda a: iv.power_real(a, -0.5), lambda s: s**-0.5,
                   lambda r: _random(r, 0.1, 3, 2)),
    "scale -2.5": (lambda a: iv.scale(-2.5, a), lambda s: -2.5 * s, lambda r: _random(r, -3, 3, 3)),
}

BINARY = {
    "add": (iv.add, np.add, (-5, 5), (-5, 5)),
    "multiply": (iv.multiply, np.multiply, (-5, 5), (-5, 5)),
    "divide": (iv.divide, np.divide, (-5, 5), (0.2, 5)),
    "minimum": (iv.minimum, np.minimum, (-5, 5), (-5, 5)),
    "maximum": (iv.maximum, np.maximum, (-5, 5), (-5, 5)),
    "atan2": (iv.atan2, np.arctan2, (-3, 3), (-3, 3)),
    "power": (iv.power, np.power, (0.1, 4), (-2, 2)),
}


def _random(rng, low, high, width):
    lo = rng.uniform(low, high)
    return lo, min(high, lo + rng.uniform(0, width))


def _enclosure(function, *intervals):
    arrays = [(np.array([lo]), np.array([hi])) for lo, hi in intervals]
    lo, hi = function(*arrays)
    return float(lo[0]), float(hi[0])


@pytest.mark.parametrize("name", sorted(UNARY))
def test_unary_enclosures_contain_samples_and_are_tight(name):
    enclosure, reference, draw = UNARY[name]
    for seed in SEEDS:
        lo, hi = draw(np.random.default_rng(seed))
        samples = reference(np.linspace(lo, hi, SAMPLES))
        e_lo, e_hi = _enclosure(enclosure, (lo, hi))
        assert e_lo <= samples.min() and e_hi >= samples.max(), (name, lo, hi, e_lo, e_hi)
        # the true extremes lie within one sampling step's change of the sampled ones
        slack = np.abs(np.diff(samples)).max(initial=0.0) + TIGHT * (1.0 + np.abs(samples).max())
        assert e_lo >= samples.min() - slack and e_hi <= samples.max() + slack


@pytest.mark.parametrize("name", sorted(BINARY))
def test_binary_enclosures_contain_samples(name):
    enclosure, reference, a_range, b_range = BINARY[name]
    for seed in SEEDS:
        rng = np.random.default_rng(seed)
        a = _random(rng, *a_range, 3)
        b = _random(rng, *b_range, 3)
        grid = np.meshgrid(np.linspace(*a, 301), np.linspace(*b, 301))
        samples = reference(grid[0], grid[1])
        e_lo, e_hi = _enclosure(enclosure, a, b)
        assert e_lo <= samples.min() and e_hi >= samples.max(), (name, a, b, e_lo, e_hi)
        if name != "atan2":  # atan2 is loose where x changes sign (still sound)
            scale = 1.0 + np.abs(samples).max()
            assert e_lo >= samples.min() - 1e-2 * scale and e_hi <= samples.max() + 1e-2 * scale


def test_bounds_are_rounded_outward_even_for_exact_results():
    """A point interval's image strictly contains the float result: rounding is covered."""
    a, b = (np.array([0.1]), np.array([0.1])), (np.array([0.3]), np.array([0.3]))
    cases = [(iv.add(a, b), 0.1 + 0.3), (iv.multiply(a, b), 0.1 * 0.3),
             (iv.divide(a, b), 0.1 / 0.3), (iv.reciprocal(b), 1 / 0.3),
             (iv.power_integer(b, 3), 0.3**3), (iv.power_real(b, 2.5), 0.3**2.5),
             (iv.sin(b), math.sin(0.3)), (iv.cos(b), math.cos(0.3)), (iv.exp(b), math.exp(0.3)),
             (iv.log(b), math.log(0.3)), (iv.sqrt(b), math.sqrt(0.3)),
             (iv.tanh(b), math.tanh(0.3)), (iv.atan(b), math.atan(0.3)),
             (iv.acos(b), math.acos(0.3)), (iv.atan2(a, b), math.atan2(0.1, 0.3))]
    for (lo, hi), value in cases:
        assert lo[0] < value < hi[0]


def test_domain_failures_are_nan():
    contains_zero = (np.array([-1.0]), np.array([2.0]))
    one = (np.array([1.0]), np.array([1.0]))
    cases = {
        "divide": iv.divide(one, contains_zero),
        "inverse power": iv.power_integer(contains_zero, -1),
        "log": iv.log((np.array([0.0]), np.array([1.0]))),
        "sqrt": iv.sqrt(contains_zero),
        "tan pole": iv.tan((np.array([1.0]), np.array([2.0]))),
        "asin": iv.asin((np.array([0.5]), np.array([1.5]))),
        "acos": iv.acos((np.array([-1.5]), np.array([0.0]))),
        "real power of a negative base": iv.power_real(contains_zero, 0.5),
    }
    for name, (lo, hi) in cases.items():
        assert np.isnan(lo[0]) and np.isnan(hi[0]), name


def test_nan_propagates_through_every_function():
    """An undefined argument makes every result undefined (regression: 0 * inf hid NaN once)."""
    nan = (np.array([np.nan]), np.array([np.nan]))
    one = (np.array([1.0]), np.array([2.0]))
    results = [f(nan) for f, _, _ in UNARY.values()]
    results += [f(nan, one) for f, _, _, _ in BINARY.values()]
    results += [f(one, nan) for f, _, _, _ in BINARY.values()]
    results += [iv.power_integer(nan, 0), iv.multiply(iv.divide(one, (np.array([-1.0]),
                                                                      np.array([1.0]))), one)]
    results += [iv.scale(2.0, nan), iv.scale(0.0, nan), iv.select_larger(nan, one, one, one),
                iv.select_smaller(one, nan, one, one)]
    for lo, hi in results:
        assert np.isnan(lo[0]) and np.isnan(hi[0])


def test_unbounded_intervals():
    everything = (np.array([-np.inf]), np.array([np.inf]))
    zero = (np.array([0.0]), np.array([0.0]))
    assert iv.multiply(zero, everything) == (0.0, 0.0) or np.all(
        np.abs(np.concatenate(iv.multiply(zero, everything))) < 1e-300)
    for function in (iv.sin, iv.cos):
        lo, hi = function(everything)
        assert (lo[0], hi[0]) == (-1.0, 1.0)
    lo, hi = iv.exp(everything)
    assert lo[0] == 0.0 and hi[0] == np.inf
    lo, hi = iv.atan(everything)
    assert lo[0] <= -np.pi / 2 and hi[0] >= np.pi / 2


def test_derivative_selectors_take_the_hull_where_the_order_is_unknown():
    a, b = (np.array([0.0, 2.0, 0.0]), np.array([1.0, 3.0, 1.0])), (
        np.array([0.5, 0.0, 1.5]), np.array([1.5, 1.0, 2.0]))
    da = (np.array([1.0, 1.0, 1.0]), np.array([1.0, 1.0, 1.0]))
    db = (np.array([-1.0, -1.0, -1.0]), np.array([-1.0, -1.0, -1.0]))
    lo, hi = iv.select_larger(a, b, da, db)
    np.testing.assert_array_equal(lo, [-1.0, 1.0, -1.0])  # unknown, a > b, a < b
    np.testing.assert_array_equal(hi, [1.0, 1.0, -1.0])
