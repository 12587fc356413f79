"""The short-step retry (systems/trajopt/short_steps.py) on the free-t_f 3-state transfer, where
SNOPT's long first steps from the straight line end infeasible (Radau D = 3) or in a coarse
local optimum whose replay misses the tolerance (Hermite-Simpson)."""

import pytest

from systems.errors import SolverFailedError
from systems.trajopt import (
    CollocationOptions,
    MultipleShootingOptions,
    OrthogonalCollocationOptions,
    SolverOptions,
    solve_trajectory,
    straight_line,
)
from systems.trajopt.catalog import make_problem
from systems.trajopt.short_steps import RETRY_STEP_LIMIT, retry_options
from systems.trajopt.solve import solve_once

RADAU = OrthogonalCollocationOptions(degree=3, points="radau")


@pytest.fixture(scope="module")
def transfer():
    problem = make_problem("nonlinear3d_transfer")
    shooting = solve_trajectory(problem, MultipleShootingOptions(), straight_line(problem))
    assert shooting.quality == "solved"
    return problem, straight_line(problem), shooting


@pytest.mark.slow
def test_radau_is_solved_after_an_infeasible_first_solve(transfer):
    problem, line, shooting = transfer
    with pytest.raises(SolverFailedError, match="Infeasible"):
        solve_once(problem, RADAU, line)
    reference = solve_trajectory(problem, RADAU, line)
    assert reference.quality == "solved"
    assert reference.cost == pytest.approx(shooting.cost, rel=1e-3)  # same held-input optimum
    assert reference.t_f == pytest.approx(shooting.t_f, rel=1e-3)


def test_hermite_simpson_is_solved_where_the_long_steps_end_acceptable(transfer):
    problem, line, shooting = transfer
    first = solve_once(problem, CollocationOptions(), line)
    assert first.quality == "acceptable" and first.replay_final_error > first.replay_tolerance
    reference = solve_trajectory(problem, CollocationOptions(), line)
    assert reference.quality == "solved"
    assert reference.replay_final_error <= reference.replay_tolerance
    # the first-order hold against the held input: O(1/N^2) apart on one optimum
    assert reference.cost == pytest.approx(shooting.cost, rel=2e-2)
    assert reference.t_f == pytest.approx(shooting.t_f, rel=1e-2)


def test_only_snopt_with_longer_steps_is_retried():
    assert retry_options(CollocationOptions()).solver.snopt_major_step_limit == RETRY_STEP_LIMIT
    assert retry_options(CollocationOptions(solver=SolverOptions(solver="ipopt"))) is None
    assert retry_options(CollocationOptions(solver=SolverOptions(
        snopt_major_step_limit=RETRY_STEP_LIMIT))) is None
