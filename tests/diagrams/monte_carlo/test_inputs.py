"""Samples and options are refused up front, naming the sample and the value, before Drake spins."""

import numpy as np
import pytest

from diagrams.monte_carlo.inputs import MAX_ABS_TIME, MonteCarloOptions, MonteCarloSamples
from systems.errors import DimensionError, ParameterError, ParameterTypeError

pytestmark = pytest.mark.timeout(300)  # a hang guard: a regression fails, CI does not stall


def _samples(x0=((0.0, 1.0), (2.0, 3.0)), starts=(0.0, 0.0), ends=(1.0, 1.0), seeds=(1, 2)):
    return MonteCarloSamples(np.array(x0, dtype=float), np.array(starts, dtype=float),
                             np.array(ends, dtype=float), np.array(seeds))


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_a_non_finite_initial_state_names_its_sample(value):
    with pytest.raises(ParameterError, match="sample 1 has the initial state .* not finite"):
        _samples(x0=((0.0, 1.0), (value, 3.0)))


@pytest.mark.parametrize("field, kwargs", [
    ("start_times", {"starts": (0.0, np.nan)}),
    ("end_times", {"ends": (1.0, np.inf)}),
    ("start_times", {"starts": (1e150, 0.0), "ends": (1e150 + 1.0, 1.0)}),
])
def test_non_finite_or_unresolvable_times_name_their_sample(field, kwargs):
    with pytest.raises(ParameterError, match=rf"{field}\[\d\] \(sample \d\)"):
        _samples(**kwargs)


def test_times_up_to_the_resolution_limit_are_accepted():
    samples = _samples(starts=(MAX_ABS_TIME - 1.0, 0.0), ends=(MAX_ABS_TIME, 1.0))
    assert samples.end_times[0] == MAX_ABS_TIME


@pytest.mark.parametrize("ends", [(1.0, 0.0), (1.0, -1.0)])
def test_an_end_not_after_its_start_names_the_sample(ends):
    with pytest.raises(ParameterError, match="sample 1 ends at .* but starts at"):
        _samples(ends=ends)


def test_seeds_must_be_non_negative_integers():
    with pytest.raises(ParameterError, match=r"seeds\[0\] \(sample 0\) is -1"):
        _samples(seeds=(-1, 2))
    with pytest.raises(ParameterTypeError, match="seeds must be integers"):
        _samples(seeds=(1.5, 2.0))
    assert _samples(seeds=(3.0, 4.0)).seeds.dtype == np.int64


@pytest.mark.parametrize("field, kwargs", [
    ("initial_states", {"x0": [["0.5", "1"], ["2", "3"]]}),
    ("initial_states", {"x0": np.array([["0.5", "1"], ["2", "3"]])}),
    ("start_times", {"starts": ["0", "0"]}),
    ("end_times", {"ends": np.array(["1", "1"])}),
])
def test_numeric_strings_are_refused_like_finite_array_does(field, kwargs):
    x0, starts, ends = kwargs.get("x0", [[0.0, 1.0], [2.0, 3.0]]), kwargs.get("starts", [0, 0]), \
        kwargs.get("ends", [1, 1])
    with pytest.raises(ParameterTypeError,
                       match=rf"MonteCarloSamples.{field} must be an array of real numbers"):
        MonteCarloSamples(x0, starts, ends, [1, 2])


def test_shapes_and_types_are_checked():
    with pytest.raises(DimensionError, match="start_times has 3 entries"):
        _samples(starts=(0.0, 0.0, 0.0))
    with pytest.raises(ParameterTypeError, match="initial_states must be"):
        MonteCarloSamples([["a", "b"]], [0.0], [1.0], [0])
    with pytest.raises(DimensionError, match=r"\(N, n\) with n >= 1"):
        MonteCarloSamples(np.zeros((2, 0)), np.zeros(2), np.ones(2), np.zeros(2, dtype=int))


def test_zero_samples_are_data_but_take_keeps_validation():
    empty = MonteCarloSamples(np.zeros((0, 2)), np.zeros(0), np.zeros(0), np.zeros(0, dtype=int))
    assert len(empty) == 0
    part = _samples().take(1, 2)
    assert len(part) == 1 and part.initial_states.tolist() == [[2.0, 3.0]]


@pytest.mark.parametrize("name, value, error", [
    ("workers", 2.5, ParameterTypeError),
    ("workers", 0, ParameterError),
    ("workers", "2", ParameterTypeError),
    ("chunk_size", 0, ParameterError),
    ("accuracy", np.inf, ParameterError),
    ("accuracy", np.nan, ParameterError),
    ("accuracy", -1e-4, ParameterError),
    ("max_step_size", np.inf, ParameterError),
    ("max_step_size", "0.1", ParameterTypeError),
    ("keep_trajectories", -1, ParameterError),
    ("integration_scheme", "rk45", ParameterError),
    ("start_method", "threads", ParameterError),
    ("state_bound", np.nan, ParameterError),
    ("run_wall_budget_s", 0.0, ParameterError),
])
def test_bad_options_raise_typed_errors_naming_the_field(name, value, error):
    with pytest.raises(error, match=f"MonteCarloOptions.{name}"):
        MonteCarloOptions(**{name: value})


def test_options_accept_integral_floats_and_disabled_budgets():
    options = MonteCarloOptions(workers=2.0, state_bound=np.inf, run_wall_budget_s=np.inf)
    assert options.workers == 2 and isinstance(options.workers, int)
    assert options.simulator_config().use_error_control
