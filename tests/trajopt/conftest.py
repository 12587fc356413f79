"""Shared fixtures: the double integrator with its closed-form min-effort solution."""

import numpy as np
import pytest

from systems.box import Box
from systems.plants.plant import Plant
from systems.trajopt import SolverOptions, TrajectoryProblem

HORIZON = 1.0
"""T of the rest-to-rest transfer over unit distance."""


def double_integrator() -> Plant:
    """x1' = x2, x2' = u, u unbounded."""
    return Plant(
        name="double_integrator",
        vector_field=lambda x, u: [x[1], u[0]],
        state_names=("position", "velocity"),
        input_names=("force",),
        input_box=Box([-np.inf], [np.inf]),
    )


def optimal_cost(T: float) -> float:
    """min int_0^T u^2 dt, rest to rest over unit distance: 12 / T^3."""
    return 12.0 / T**3


def optimal_input(t, T: float):
    """u*(t) = 6 / T^2 - 12 t / T^3."""
    return 6.0 / T**2 - 12.0 * np.asarray(t) / T**3


@pytest.fixture
def rest_to_rest():
    def make(num_segments: int = 20, T: float = HORIZON) -> TrajectoryProblem:
        return TrajectoryProblem(
            plant=double_integrator(), num_segments=num_segments,
            initial_state=np.array([0.0, 0.0]), goal_state=np.array([1.0, 0.0]),
            final_time=T, name="double_integrator_rest_to_rest",
        )

    return make


CLOSED_FORM_SOLVER = SolverOptions(optimality_tolerance=1e-9)
"""The closed-form checks ask SNOPT for more than its default 1e-6 optimality: with the
limited-memory Hessian (programs above 75 variables) the inputs of the 92-variable Legendre
program stopped 1.1e-4 from the closed form at 1e-6 (the cost within 1e-9)."""

INPUT_TOLERANCE = 1e-4
"""|u - u*|: SNOPT stops at optimality tolerance 1e-6 on a cost of curvature ~h, which leaves
the inputs within about 1e-5 of the optimum (the cost itself to 1e-8)."""


def held_input_factor(num_segments: int) -> float:
    """The discrete problem with u held on N equal segments has the closed form
    u_k = -b (t_k+1/2 - T/2), b = 1 / (h sum_k (t_k+1/2 - T/2)^2) = 12 N^2 / ((N^2 - 1) T^3),
    so cost and midpoint inputs are the continuous ones times N^2 / (N^2 - 1)."""
    return num_segments**2 / (num_segments**2 - 1.0)


def _assert_matches_double_integrator(reference, num_segments: int, held_input: bool,
                                      T: float = HORIZON) -> None:
    """Cost 12/T^3 and u*(t) = 6/T^2 - 12t/T^3: exactly for a first-order hold (u* is linear);
    for a held input, the discrete closed form of ``held_input_factor``, which tends to them."""
    if held_input:
        factor = held_input_factor(num_segments)
        assert reference.cost == pytest.approx(optimal_cost(T) * factor, rel=1e-8)
        mid = (np.arange(num_segments) + 0.5) * T / num_segments
        np.testing.assert_allclose(reference.u(mid)[0], factor * optimal_input(mid, T),
                                   atol=INPUT_TOLERANCE)
    else:
        assert reference.cost == pytest.approx(optimal_cost(T), rel=1e-8)
        t = np.linspace(0.0, T, 101)
        np.testing.assert_allclose(reference.u(t)[0], optimal_input(t, T), atol=INPUT_TOLERANCE)
    np.testing.assert_allclose(reference.x_final, [1.0, 0.0], atol=1e-8)
    assert reference.replay_final_error < 1e-8


def _assert_reaches_goal(reference, problem, replay_bound: float,
                         deviation_bound: float | None = None) -> None:
    """The NLP's final state is the goal and the open-loop replay lands within the bound.

    ``deviation_bound`` (default 10 x replay_bound) bounds max_t |x(t) - x_ref(t)|, which
    also contains the cubic-Hermite interpolation error of x_ref between the knots.
    """
    deviation_bound = 10 * replay_bound if deviation_bound is None else deviation_bound
    np.testing.assert_allclose(reference.x_final, problem.goal_state, atol=1e-6)
    np.testing.assert_allclose(reference.states[:, 0], problem.initial_state, atol=1e-9)
    assert reference.replay_final_error < replay_bound
    assert reference.replay_max_deviation < deviation_bound
    assert np.all(np.abs(reference.inputs) <= problem.input_box.upper + 1e-6)
    assert reference.max_defect < 1e-6
    assert reference.iterations > 0
    assert np.isfinite(reference.cost) and reference.solve_s > 0 and reference.build_s > 0


@pytest.fixture
def assert_matches_double_integrator():
    return _assert_matches_double_integrator


@pytest.fixture
def assert_reaches_goal():
    return _assert_reaches_goal
