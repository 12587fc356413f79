"""The default of solve_trajectory without a guess: the straight line and the held start, the
better kept (systems/trajopt/solve.py, solve_default_starts)."""

import numpy as np
import pytest

from systems.executors import InProcessExecutor
from systems.trajopt import (
    CollocationOptions,
    SolverOptions,
    held_start,
    solve_default_starts,
    solve_trajectory,
    straight_line,
)
from systems.trajopt.catalog import make_problem, pendulum_swing_up
from systems.trajopt.solve import HELD_ITERATIONS, held_budget


@pytest.mark.slow
def test_the_cartpole_default_reaches_the_better_basin():
    """From the straight line SNOPT stops at 50.14; the held start reaches the one-and-a-half
    pump optimum (34.05 with the first-order hold), which the default keeps."""
    problem = make_problem("cartpole_swing_up", 40, fixed_time=True)
    line = solve_trajectory(problem, guess=straight_line(problem))
    held = solve_trajectory(problem, guess=held_start(problem))
    result = solve_default_starts(problem)
    assert line.cost > 50.0 and result.best.cost < 35.0
    assert result.best_index == 1 and result.starts[1].kind == "held"
    assert result.best.cost == pytest.approx(held.cost, rel=1e-6)
    assert result.best.quality == "solved"
    np.testing.assert_allclose(result.best.x_final, problem.goal_state, atol=1e-6)
    assert solve_trajectory(problem).cost == pytest.approx(result.best.cost, rel=1e-12)


@pytest.mark.parametrize("fixed", [True, False], ids=["one optimum", "failed held start"])
def test_the_straight_line_solve_is_kept_unless_beaten_by_a_usable_start(fixed):
    """t_f fixed: both starts reach 8.911; free t_f: the held start's 5.97 fails its replay."""
    problem = make_problem("pendulum_swing_up", fixed_time=fixed)
    line = solve_trajectory(problem, guess=straight_line(problem))
    result = solve_default_starts(problem)
    assert [r.kind for r in result.starts] == ["first", "held"]
    held = result.starts[1]
    assert held.quality == "failed" if not fixed else held.cost == pytest.approx(line.cost)
    assert result.best_index == 0
    np.testing.assert_array_equal(result.best.states, line.states)


def test_the_held_start_sits_at_the_start_until_the_last_knot():
    problem = pendulum_swing_up(num_segments=8)
    guess = held_start(problem)
    np.testing.assert_array_equal(guess.states[:, :-1],
                                  np.repeat(problem.start_point[:, None], 8, axis=1))
    np.testing.assert_array_equal(guess.states[:, -1], problem.goal_point)
    assert guess.t_f == pytest.approx(problem.t_f_guess)


def test_the_held_start_is_budgeted_by_the_straight_lines_iterations():
    problem = pendulum_swing_up(num_segments=10)
    line = solve_trajectory(problem, guess=straight_line(problem))
    factor, floor = HELD_ITERATIONS
    capped = held_budget(CollocationOptions(), line, 0.1)
    assert capped.solver.max_iterations == max(factor * line.iterations, floor)
    assert held_budget(CollocationOptions(solver=SolverOptions(max_iterations=5)), line,
                       0.1).solver.max_iterations == 5
    timed = held_budget(CollocationOptions(), None, 2.0)  # the straight line raised in 2 s
    assert timed.solver.time_limit_s == pytest.approx(4.0)
    assert timed.solver.max_iterations == CollocationOptions().solver.max_iterations


def test_on_an_executor_both_starts_run_and_the_same_one_is_kept():
    problem = make_problem("pendulum_swing_up", 10, fixed_time=True)
    serial = solve_default_starts(problem)
    with InProcessExecutor() as executor:
        pooled = solve_default_starts(problem, executor=executor)
    assert [r.kind for r in pooled.starts] == ["first", "held"]
    assert pooled.best_index == serial.best_index
    np.testing.assert_array_equal(pooled.best.states, serial.best.states)
