"""Solving a program: the size guard, Ctrl-C, the solver verdict's bookkeeping."""

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from systems.errors import ParameterError, SolverFailedError
from systems.trajopt import (
    MultipleShootingOptions,
    OrthogonalCollocationOptions,
    SolverOptions,
    guess_from_samples,
    solve_trajectory,
)
from systems.trajopt.catalog import make_problem, pendulum_swing_up


def test_size_guard_refuses_before_building_and_says_the_cost():
    problem = pendulum_swing_up(num_segments=2000, fixed_time=True)
    with pytest.raises(ParameterError, match="18002 decision variables.*max_variables = 10000"):
        solve_trajectory(problem, OrthogonalCollocationOptions(
            solver=SolverOptions(max_variables=10_000)))
    with pytest.raises(ParameterError, match="full-memory SNOPT Hessian would take 2.4 GiB"):
        solve_trajectory(problem, OrthogonalCollocationOptions(
            solver=SolverOptions(hessian="full")))


CTRL_C_SCRIPT = textwrap.dedent("""
    import os, signal, threading, time
    from systems.trajopt.catalog import make_problem
    from systems.trajopt import OrthogonalCollocationOptions, solve_trajectory
    problem = make_problem("cartpole_swing_up", 200, fixed_time=False)
    threading.Timer(2.0, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
    start = time.perf_counter()
    try:
        solve_trajectory(problem, OrthogonalCollocationOptions())
        print("FINISHED")
    except KeyboardInterrupt:
        print(f"INTERRUPTED after {time.perf_counter() - start:.1f} s")
""")


@pytest.mark.slow
def test_ctrl_c_stops_a_long_solve():
    """A 200-segment free-t_f cart-pole (runs for minutes) stops at the next callback after
    SIGINT and raises KeyboardInterrupt (the subprocess timeout is only a hang guard)."""
    done = subprocess.run([sys.executable, "-c", CTRL_C_SCRIPT], capture_output=True,
                          text=True, timeout=120, cwd=".")
    assert "INTERRUPTED" in done.stdout, done.stdout + done.stderr


@pytest.mark.parametrize("solver", ["snopt", "ipopt"])
def test_time_limit_stops_the_solve_with_its_status(solver):
    problem = make_problem("cartpole_swing_up", 40, fixed_time=True)
    with pytest.raises(SolverFailedError) as info:
        solve_trajectory(problem, MultipleShootingOptions(
            solver=SolverOptions(solver=solver, time_limit_s=0.02)))
    assert info.value.status == "time limit" or "Wall time" in info.value.status


def test_a_nan_guess_is_refused_before_the_solve():
    """Issue 10: a NaN guess solved to 'kSolutionFound' with t_f = 10 and replay error 5.5."""
    t = np.linspace(0.0, 2.0, 5)
    with pytest.raises(ParameterError, match="states must not contain NaN"):
        guess_from_samples(t, np.vstack([np.full(5, np.nan), np.zeros(5)]), np.zeros((1, 5)))
