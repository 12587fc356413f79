r"""Drake's DirectCollocation: the cross-check of the Hermite-Simpson transcription.

``CollocationOptions(derivatives="drake")`` solves the same NLP as the default
transcription (:mod:`systems.trajopt.hermite_simpson_collocation`) through Drake's
DirectCollocation, which evaluates each segment's defect on an AutoDiffXd
copy of the plant's Drake system. The tests check that both reach the same
optimum; the default is faster (one vectorized numpy call per evaluation).

The state is a cubic Hermite spline through the N + 1 knots with slopes
f(x_k, u_k), the input is a first-order hold; the defect at each segment
midpoint

.. math::

    c_k = -\frac{3}{2h}(x_k - x_{k+1}) - \frac{1}{4}(f_k + f_{k+1})
          - f\big(\tfrac12(x_k + x_{k+1}) + \tfrac{h}{8}(f_k - f_{k+1}),\;
                  \tfrac12(u_k + u_{k+1})\big)

is constrained to zero (eq. 2.2.5c in Hermite-Simpson form). Segments have
equal length h = t_f / N. The running cost is integrated by Simpson's rule,
exact for u'Ru under the first-order hold:
:math:`\int_{t_k}^{t_{k+1}} u^\top R u\,dt = \tfrac{h}{3}(u_k^\top R u_k +
u_k^\top R u_{k+1} + u_{k+1}^\top R u_{k+1})`.
"""

from __future__ import annotations

import numpy as np
from pydrake.planning import DirectCollocation
from pydrake.symbolic import Expression
from pydrake.trajectories import PiecewisePolynomial

from systems.trajopt.guess import resample_guess
from systems.trajopt.hermite_simpson_defects import hermite_simpson_defects
from systems.trajopt.options import CollocationOptions
from systems.trajopt.problem import TrajectoryProblem
from systems.trajopt.reference import Reference
from systems.trajopt.transcription import (
    Knots,
    add_final_input,
    add_path_constraints,
    assemble_reference,
    initial_guess,
    solve_program,
    timed_build,
)

METHOD = "collocation"


def _expressions(variables) -> np.ndarray:
    return np.array([Expression(v) for v in variables])


def _add_running_cost(problem: TrajectoryProblem, dircol: DirectCollocation) -> None:
    prog = dircol.prog()
    R = problem.input_weight
    for k in range(problem.num_segments):
        h = dircol.time_step(k)[0]
        ua, ub = dircol.input(k), dircol.input(k + 1)
        cost = h / 3.0 * (ua @ R @ ua + ua @ R @ ub + ub @ R @ ub)
        if problem.has_state_cost and problem.plant.route == "numeric":
            _add_numeric_state_cost(problem, dircol, k)
        elif problem.has_state_cost:
            xa, xb = _expressions(dircol.state(k)), _expressions(dircol.state(k + 1))
            fa = problem.plant.vector_field(xa, _expressions(ua))
            fb = problem.plant.vector_field(xb, _expressions(ub))
            x_mid = 0.5 * (xa + xb) + h / 8.0 * (fa - fb)
            Q, g = problem.state_weight, problem.goal_point
            cost = cost + h / 6.0 * ((xa - g) @ Q @ (xa - g) + 4 * (x_mid - g) @ Q @ (x_mid - g)
                                     + (xb - g) @ Q @ (xb - g))
        prog.AddCost(cost).evaluator().set_description(f"running cost [{k}]")
    if problem.free_final_time and problem.time_weight > 0:
        steps = np.array([dircol.time_step(k)[0] for k in range(problem.num_segments)])
        prog.AddLinearCost(problem.time_weight * np.ones(steps.size), 0.0, steps)


def _add_numeric_state_cost(problem: TrajectoryProblem, dircol: DirectCollocation,
                            k: int) -> None:
    """Simpson's state cost of segment k as a function of (h, x_k, x_k+1, u_k, u_k+1), f
    evaluated by a numeric-route plant in Drake's scalar type (float or AutoDiffXd)."""
    n, m = problem.n, problem.m
    Q, g = problem.state_weight, problem.goal_point

    def cost(z):
        h, xa, xb = z[0], z[1:1 + n], z[1 + n:1 + 2 * n]
        ua, ub = z[1 + 2 * n:1 + 2 * n + m], z[1 + 2 * n + m:]
        fa = problem.plant.vector_field(xa, ua)
        fb = problem.plant.vector_field(xb, ub)
        x_mid = 0.5 * (xa + xb) + h / 8.0 * (fa - fb)
        return h / 6.0 * ((xa - g) @ Q @ (xa - g) + 4 * (x_mid - g) @ Q @ (x_mid - g)
                          + (xb - g) @ Q @ (xb - g))

    variables = np.concatenate([dircol.time_step(k), dircol.state(k), dircol.state(k + 1),
                                dircol.input(k), dircol.input(k + 1)])
    dircol.prog().AddCost(cost, variables, description=f"state cost [{k}]")


def _add_bounds(problem: TrajectoryProblem, dircol: DirectCollocation) -> None:
    prog = dircol.prog()
    N = problem.num_segments
    for k in range(N + 1):
        if np.any(np.isfinite(problem.input_box.lower)) or np.any(
                np.isfinite(problem.input_box.upper)):
            prog.AddBoundingBoxConstraint(
                problem.input_box.lower, problem.input_box.upper, dircol.input(k)
            ).evaluator().set_description(f"input bounds [{k}]")
        if 0 < k < N and not np.all(np.isinf(np.r_[problem.state_box.lower,
                                                    problem.state_box.upper])):
            prog.AddBoundingBoxConstraint(
                problem.state_box.lower, problem.state_box.upper, dircol.state(k)
            ).evaluator().set_description(f"state bounds [{k}]")
        add_path_constraints(prog, problem, _expressions(dircol.state(k)),
                             _expressions(dircol.input(k)), f"{k}")
    start, goal = problem.initial_set, problem.goal_set
    prog.AddBoundingBoxConstraint(start.lower, start.upper, dircol.initial_state()
                                  ).evaluator().set_description("initial state")
    prog.AddBoundingBoxConstraint(goal.lower, goal.upper, dircol.final_state()
                                  ).evaluator().set_description("goal")
    add_final_input(prog, problem, dircol.input(N))


def build_collocation(
    problem: TrajectoryProblem, guess: Reference | None = None
) -> DirectCollocation:
    """The DirectCollocation program of ``problem`` with its initial guess set."""
    N = problem.num_segments
    system = problem.plant.drake_system()
    context = system.CreateDefaultContext()
    dircol = DirectCollocation(
        system, context, num_time_samples=N + 1,
        minimum_time_step=problem.t_f_lower / N, maximum_time_step=problem.t_f_upper / N,
        input_port_index=system.get_input_port(0).get_index(),
    )
    dircol.AddEqualTimeIntervalsConstraints()
    _add_bounds(problem, dircol)
    _add_running_cost(problem, dircol)
    final_cost = problem.final_cost(_expressions(dircol.final_state()))
    if isinstance(final_cost, Expression):
        dircol.prog().AddCost(final_cost).evaluator().set_description("final cost")
    fractions = np.linspace(0.0, 1.0, N + 1)
    t_f, x_guess, u_guess = resample_guess(problem, guess, fractions)
    times = fractions * t_f
    dircol.SetInitialTrajectory(PiecewisePolynomial.FirstOrderHold(times, u_guess),
                                PiecewisePolynomial.FirstOrderHold(times, x_guess))
    return dircol


def solve_drake_collocation(
    problem: TrajectoryProblem, options: CollocationOptions, guess: Reference | None = None,
) -> Reference:
    """Solve by Drake's DirectCollocation; raises SolverFailedError on failure."""
    dircol, build_s = timed_build(lambda: build_collocation(problem, guess))
    prog = dircol.prog()
    outcome = solve_program(prog, initial_guess(prog), options.solver,
                            f"collocation (Drake) of {problem.name or 'problem'}")
    result = outcome.result
    times = np.asarray(dircol.GetSampleTimes(result), dtype=float)
    states = np.asarray(dircol.GetStateSamples(result), dtype=float)
    inputs = np.asarray(dircol.GetInputSamples(result), dtype=float)
    defect = float(np.max(np.abs(hermite_simpson_defects(problem, times, states, inputs))))
    return assemble_reference(problem, METHOD, Knots(times, states, inputs, "foh"), outcome,
                              build_s, defect, options.solver)
