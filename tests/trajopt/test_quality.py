"""Quality verdicts: solver exits that are not clean, replay errors against the scaled tolerance."""

import numpy as np
import pytest
from pydrake.solvers import IpoptSolver, MathematicalProgram
from pydrake.solvers import SolverOptions as DrakeSolverOptions

from systems.trajopt import CollocationOptions, SolverOptions, solve_trajectory, straight_line
from systems.trajopt.catalog import make_problem, pendulum_swing_up
from systems.trajopt.quality import replay_verdict, state_scale, worst
from systems.trajopt.solve import solve_once
from systems.trajopt.transcription import solver_verdict


def test_snopt_info_3_is_acceptable_not_solved():
    """Optimality 1e-12 is beyond SNOPT's reach here: it stops with info 3."""
    problem = pendulum_swing_up(num_segments=10, fixed_time=True)
    reference = solve_trajectory(problem, CollocationOptions(
        SolverOptions(optimality_tolerance=1e-12)))
    assert "SNOPT info 3" in reference.status
    assert reference.quality == "acceptable"
    assert "optimality not certified" in reference.quality_detail
    clean = solve_trajectory(problem, CollocationOptions())
    assert "SNOPT info 1" in clean.status and clean.quality == "solved"


def test_ipopt_acceptable_point_is_acceptable():
    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(2)
    prog.AddConstraint(lambda v: np.array([v[0] ** 2 + v[1] ** 2]), [1.0], [1.0], z)
    prog.AddCost(z[0] + z[1])
    options = DrakeSolverOptions()
    for name, value in (("acceptable_iter", 1), ("acceptable_tol", 1e3), ("tol", 1e-30)):
        options.SetOption(IpoptSolver.id(), name, value)
    result = IpoptSolver().Solve(prog, np.array([0.3, 0.2]), options)
    assert result.is_success()  # Drake calls it a success...
    assert solver_verdict(result, "ipopt") == "acceptable"  # ...we do not
    clean = IpoptSolver().Solve(prog, np.array([0.3, 0.2]))
    assert solver_verdict(clean, "ipopt") == "solved"


def test_replay_verdict_thresholds():
    options = SolverOptions(replay_tolerance=0.01, replay_failure=0.1)
    assert replay_verdict(0.009, 1.0, options) == ("solved", 0.01)
    assert replay_verdict(0.05, 1.0, options)[0] == "acceptable"
    assert replay_verdict(0.5, 1.0, options)[0] == "failed"
    assert replay_verdict(float("nan"), 1.0, options)[0] == "failed"
    assert worst("solved", "acceptable", "solved") == "acceptable"


def test_a_replay_that_misses_by_far_is_failed():
    """The cart-pole with free t_f by Hermite-Simpson at N = 40: the NLP converges, but the
    open-loop replay misses the goal by more than the state range allows (issue: 9.4)."""
    problem = make_problem("cartpole_swing_up", 40, fixed_time=False)
    reference = solve_once(problem, None, straight_line(problem))  # solve_trajectory solves it
    assert "SNOPT info 1" in reference.status
    assert reference.replay_final_error > 0.2 * state_scale(reference)
    assert reference.quality == "failed"
    assert reference.replay_tolerance == pytest.approx(0.02 * state_scale(reference))
