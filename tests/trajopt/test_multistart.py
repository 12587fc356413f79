"""Multi-start: never worse than one start, the cart-pole's best optimum, pools, errors."""

import dataclasses
import multiprocessing
import os
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from systems.errors import ParameterError
from systems.process_pools import idle_worker_pids, shutdown_process_pools
from systems.trajopt import (
    CollocationOptions,
    MultipleShootingOptions,
    MultiStartOptions,
    PathConstraint,
    solve_multistart,
    solve_trajectory,
)
from systems.trajopt.catalog import make_problem, pendulum_swing_up
from systems.trajopt.guess import straight_line

ROOT = Path(__file__).resolve().parents[2]
CARTPOLE_TARGET = 34.0
"""The issue's bound for the cart-pole at N = 40 by Hermite-Simpson (CasADi found 33.79)."""


@pytest.mark.parametrize("options", [CollocationOptions(), MultipleShootingOptions()],
                         ids=["collocation", "multiple_shooting"])
@pytest.mark.slow
def test_never_worse_than_a_single_start_from_the_same_guess(options):
    problem = pendulum_swing_up()
    single = solve_trajectory(problem, options)
    result = solve_multistart(problem, options, MultiStartOptions(starts=4, seed=3))
    assert result.starts[0].kind == "first"
    assert result.starts[0].cost == pytest.approx(single.cost, rel=1e-12)
    assert result.best.cost <= single.cost + 1e-12
    assert len(result.rows()) == 4 and result.best.quality != "failed"
    assert result.spread >= 0.0


@pytest.mark.slow
def test_cartpole_reaches_the_better_optimum():
    """From the straight line SNOPT (and CasADi's IPOPT) stop at 50.06; the seeded rollouts
    find the one-and-a-half-pump optimum 33.79 of the separated Hermite-Simpson form."""
    problem = make_problem("cartpole_swing_up", 40, fixed_time=True)
    result = solve_multistart(problem, CollocationOptions(midpoint_input=True),
                              MultiStartOptions(starts=4, seed=0))
    assert result.starts[0].cost > 50.0
    assert result.best.cost <= CARTPOLE_TARGET
    assert result.best.quality == "solved"
    np.testing.assert_allclose(result.best.x_final, problem.goal_state, atol=1e-6)
    assert abs(result.best.u_final[0]) <= 1e-8


def test_a_process_pool_gives_the_same_result():
    problem = pendulum_swing_up(num_segments=10)
    multistart = MultiStartOptions(starts=3, seed=1)
    serial = solve_multistart(problem, CollocationOptions(), multistart)
    # not Linux's default "fork": this process runs threads (tests/conftest.py fails a fork)
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("forkserver")) as pool:
        pooled = solve_multistart(problem, CollocationOptions(), multistart, executor=pool)
    assert [r.cost for r in pooled.starts] == [r.cost for r in serial.starts]
    np.testing.assert_array_equal(pooled.best.states, serial.best.states)


def test_an_unpicklable_problem_is_refused_for_workers():
    base = pendulum_swing_up(num_segments=10, fixed_time=True)
    closure = PathConstraint("closure", lambda x, u: [x[0] + 10.0])  # lambdas do not pickle
    problem = dataclasses.replace(base, path_constraints=(closure,))
    with pytest.raises(ParameterError, match="workers=1"):
        solve_multistart(problem, CollocationOptions(), MultiStartOptions(starts=2, workers=2))


def test_options_are_validated():
    with pytest.raises(ParameterError, match="MultiStartOptions.starts"):
        MultiStartOptions(starts=0)
    with pytest.raises(ParameterError, match="MultiStartOptions.workers"):
        MultiStartOptions(workers=2.5)
    with pytest.raises(ParameterError, match="MultiStartOptions.perturbation"):
        MultiStartOptions(perturbation=float("nan"))


def test_solve_trajectory_takes_the_multistart_option():
    problem = pendulum_swing_up(num_segments=10)
    guess = straight_line(problem)
    best = solve_trajectory(problem, CollocationOptions(), guess,
                            multistart=MultiStartOptions(starts=2))
    assert best.cost <= solve_trajectory(problem, CollocationOptions(), guess).cost + 1e-12


def test_workers_give_the_serial_result_and_are_kept_for_the_next_multistart():
    problem = pendulum_swing_up(num_segments=10)
    multistart = MultiStartOptions(starts=3, seed=1)
    serial = solve_multistart(problem, CollocationOptions(), multistart)
    shutdown_process_pools()
    pooled = solve_multistart(problem, CollocationOptions(),
                              dataclasses.replace(multistart, workers=2))
    kept = set(idle_worker_pids())
    again = solve_multistart(problem, CollocationOptions(),
                             dataclasses.replace(multistart, workers=2))
    assert len(kept) == 2 and set(idle_worker_pids()) == kept
    for result in (pooled, again):
        assert [r.cost for r in result.starts] == [r.cost for r in serial.starts]
        np.testing.assert_array_equal(result.best.states, serial.best.states)
    shutdown_process_pools()
    assert not idle_worker_pids()


UNGUARDED_SCRIPT = """
from systems.errors import ExecutorStartError
from systems.trajopt import CollocationOptions, MultiStartOptions, solve_multistart
from systems.trajopt.catalog import pendulum_swing_up

print("top level", flush=True)
try:  # no `if __name__ == "__main__":`: every worker runs this again while it starts
    solve_multistart(pendulum_swing_up(num_segments=10), CollocationOptions(),
                     MultiStartOptions(starts=2, workers=2))
except ExecutorStartError as error:
    print("refused:", error, flush=True)
    raise SystemExit(4)
"""


@pytest.mark.timeout(240)
def test_a_script_without_a_main_guard_is_refused_in_one_line_with_the_fix(tmp_path):
    script = tmp_path / "unguarded.py"
    script.write_text(UNGUARDED_SCRIPT)
    done = subprocess.run([sys.executable, str(script)], cwd=ROOT, capture_output=True,
                          text=True, env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=200)
    assert done.returncode == 4, done.stdout + done.stderr
    refusal = [line for line in done.stdout.splitlines() if line.startswith("refused:")]
    assert len(refusal) == 1 and 'if __name__ == "__main__":' in refusal[0]
    assert "workers=1" in refusal[0]
