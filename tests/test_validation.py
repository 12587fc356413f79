"""The shared argument checks: each bad value gets the typed error that names it."""

import math

import numpy as np
import pytest

from systems.errors import DimensionError, ParameterError, ParameterTypeError
from systems.validation import (
    finite_array,
    instance_of,
    integer,
    nonnegative_real,
    one_of,
    positive_integer,
    positive_real,
    real,
)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, 0.0, -1.0])
def test_positive_real_refuses_nan_inf_and_nonpositive(value):
    with pytest.raises(ParameterError, match="Options.tau"):
        positive_real(value, "Options.tau")


@pytest.mark.parametrize("value", ["0.1", None, True, [0.1], object()])
def test_numbers_refuse_other_types_with_a_type_error(value):
    with pytest.raises(ParameterTypeError, match="Options.tau must be a real number") as info:
        positive_real(value, "Options.tau")
    assert isinstance(info.value, TypeError) and isinstance(info.value, ValueError)


def test_real_bounds_and_conversion():
    assert real(np.float32(0.5), "x", lower=0.0, upper=1.0) == 0.5
    assert real(np.array(2), "x") == 2.0
    assert real(math.inf, "x", allow_inf=True) == math.inf
    with pytest.raises(ParameterError, match="must be > 0"):
        real(0.0, "x", lower=0.0, lower_open=True)
    with pytest.raises(ParameterError, match="must be <= 1"):
        real(1.5, "x", upper=1.0)
    with pytest.raises(ParameterError, match="not NaN"):
        real(math.nan, "x", allow_inf=True)
    assert nonnegative_real(0.0, "x") == 0.0


@pytest.mark.parametrize("value", [2.7, "3", True, math.nan, None])
def test_integers_refuse_fractions_strings_bools_nan(value):
    with pytest.raises(ParameterTypeError, match="substeps must be an integer"):
        positive_integer(value, "substeps")


def test_integer_ranges():
    assert positive_integer(4.0, "n") == 4
    assert integer(np.int64(-3), "k", lower=-5) == -3
    with pytest.raises(ParameterError, match="workers must be <= 8"):
        positive_integer(64, "workers", upper=8)
    with pytest.raises(ParameterError, match=">= 1"):
        positive_integer(0, "workers")


def test_finite_array_shape_and_values():
    np.testing.assert_array_equal(finite_array(0.5, "w", shape=(1,)), [0.5])
    assert finite_array([[1, 2]], "X", shape=(None, 2)).shape == (1, 2)
    with pytest.raises(DimensionError, match=r"X must have shape \(N, 3\), got \(1, 2\)"):
        finite_array([[1, 2]], "X", shape=(None, 3))
    with pytest.raises(ParameterError, match="entry 1 is nan"):
        finite_array([0.0, math.nan], "goal_state")
    with pytest.raises(ParameterError):
        finite_array([math.inf], "goal_state")
    assert finite_array([math.inf], "bound", allow_inf=True)[0] == math.inf
    with pytest.raises(ParameterTypeError):
        finite_array(["a", "b"], "goal_state")
    for numeric_text in ("10", ["1", "2"], np.array(["1.5"])):
        with pytest.raises(ParameterTypeError, match="Q must be an array of real numbers"):
            finite_array(numeric_text, "Q")
    with pytest.raises(ParameterTypeError):
        finite_array([True, False], "mask")
    np.testing.assert_array_equal(finite_array(np.array([1, 2.5], dtype=object), "x"), [1, 2.5])


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, np.float64(math.nan),
                                   np.array(math.inf)])
def test_finite_array_refuses_a_bare_nan_or_inf_with_a_parameter_error(value):
    with pytest.raises(ParameterError, match=r"eta must not be NaN or inf, got (nan|-?inf)"):
        finite_array(value, "eta")
    if not math.isnan(float(value)):
        assert finite_array(value, "bound", allow_inf=True) == float(value)
    else:
        with pytest.raises(ParameterError, match="bound must not be NaN, got nan"):
            finite_array(value, "bound", allow_inf=True)


def test_choices_and_instances():
    assert one_of("snopt", "solver", ("snopt", "ipopt")) == "snopt"
    with pytest.raises(ParameterError, match=r"one of \('snopt', 'ipopt'\)"):
        one_of("knitro", "solver", ("snopt", "ipopt"))
    with pytest.raises(ParameterTypeError, match="solver must be a dict"):
        instance_of("ipopt", "solver", dict)
