"""The worst-case disturbance search on x' = w, where the worst case is known in closed form."""

from dataclasses import dataclass

import numpy as np
import pytest
from pydrake.systems.primitives import MatrixGain

from diagrams.closed_loop import assemble_closed_loop
from diagrams.monte_carlo import MonteCarloOptions
from diagrams.worst_case import (
    ScheduledDisturbance,
    ScheduleSource,
    WorstCaseOptions,
    search_worst_disturbance,
)
from systems.box import Box
from systems.errors import DimensionError, ParameterError, ParameterTypeError
from systems.plants import Plant

W, HOLD, T = 0.3, 0.1, 1.0
EXACT = 1e-12
"""x' = w with w piecewise constant on whole holds integrates exactly (RK3 of a constant)."""


def drift(n: int = 1) -> Plant:
    return Plant(name=f"drift{n}", vector_field=lambda x, u: [0.0 * x[i] + 0.0 * u[0]
                                                               for i in range(n)],
                 state_names=tuple(f"x{i}" for i in range(n)), input_names=("u",),
                 input_box=Box([-1.0], [1.0]))


@dataclass(frozen=True, eq=False)
class ZeroInputFactory:
    """x' = w under u = 0: a closed-loop factory with a disturbance field."""

    plant: Plant
    disturbance: object = None

    def build(self):
        gain = MatrixGain(np.zeros((self.plant.m, self.plant.n)))
        return assemble_closed_loop(self.plant, gain, self.disturbance)


def final_state(record) -> float:
    return float(record.final_state[0])


def switch_objective(record) -> float:
    """2 x(T/2) - x(T): worst for w = +W on the first half and -W on the second, value W T."""
    x = record.signals["state"]
    return 2.0 * float(np.interp(0.5 * T, x.times, x.values[0])) - float(record.final_state[0])


SEARCH = WorstCaseOptions(segments=4, max_evaluations=60)


def search(objective, options=SEARCH, seed=1, plant=None, bound=(W,)):
    return search_worst_disturbance(ZeroInputFactory(plant or drift()), bound, HOLD, objective,
                                    np.zeros(len(bound)), 0.0, T, np.random.default_rng(seed),
                                    options, MonteCarloOptions(max_step_size=0.01))


def test_a_constant_vertex_is_found_when_it_is_the_worst():
    result = search(final_state)
    assert result.objective == pytest.approx(W * T, abs=EXACT)
    assert np.all(result.values == W) and result.zero_objective == 0.0
    assert result.evaluations <= 60 and result.history.max() == result.objective


def test_a_switching_worst_case_is_found_by_the_coordinate_ascent():
    result = search(switch_objective)
    assert result.objective == pytest.approx(W * T, abs=1e-9)
    w = result.w(np.arange(10) * HOLD + 0.5 * HOLD).reshape(-1)
    assert np.all(w[:5] == W) and np.all(w[5:] == -W)
    # no constant w does better than 0 here: the search went beyond the candidates
    constant = search(switch_objective, WorstCaseOptions(segments=1, refinements=0,
                                                         random_starts=0, max_evaluations=3))
    assert constant.objective == pytest.approx(0.0, abs=1e-9)


def test_the_applied_disturbance_is_the_schedule_and_stays_in_its_bound():
    result = search(final_state, WorstCaseOptions(segments=5, refinements=0, random_starts=3,
                                                  max_evaluations=12), plant=drift(2),
                    bound=(W, 0.0))
    assert np.all(np.abs(result.values[:, 0]) == W) and np.all(result.values[:, 1] == 0.0)
    x = result.record.signals["state"]
    expected = np.cumsum(np.repeat(result.values[:, 0], result.steps_per_segment)) * HOLD
    at_holds = np.interp(np.arange(1, 11) * HOLD, x.times, x.values[0])
    np.testing.assert_allclose(at_holds, expected, atol=1e-12)
    np.testing.assert_allclose(x.values[1], 0.0, atol=0.0)


def test_the_search_is_reproducible_and_seeded():
    first, again = search(switch_objective, seed=5), search(switch_objective, seed=5)
    np.testing.assert_array_equal(first.history, again.history)
    np.testing.assert_array_equal(first.values, again.values)


def test_bad_arguments_are_refused():
    with pytest.raises(ParameterError, match=r"\[-W, W\]"):
        ScheduleSource(np.array([W]), HOLD).set_schedule([[2 * W]], 1)
    with pytest.raises(ParameterError, match="bound must be >= 0"):
        ScheduledDisturbance([-1.0], HOLD)
    with pytest.raises(ParameterError, match="hold_interval"):
        ScheduledDisturbance([W], 0.0)
    with pytest.raises(ParameterTypeError, match="'disturbance' dataclass field"):
        search_worst_disturbance(object(), [W], HOLD, final_state, [0.0], 0.0, T,
                                 np.random.default_rng(0))
    with pytest.raises(DimensionError, match="n = 1"):
        search(final_state, bound=(W, W))
    with pytest.raises(ParameterError, match="end_time"):
        search_worst_disturbance(ZeroInputFactory(drift()), [W], HOLD, final_state, [0.0], 1.0,
                                 1.0, np.random.default_rng(0))
    with pytest.raises(ParameterError, match="finite"):
        search(lambda record: float("nan"))
