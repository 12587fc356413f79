"""Running the NLP solver, assembling the Reference, and the one entry point for every method.

``solve_trajectory(problem, options, guess)`` picks the method from the type of
``options``. A solve that does not succeed raises :class:`SolverFailedError`
with the solver status and the names of the violated constraints; it never
returns a Reference that looks fine.
"""

from __future__ import annotations

import logging
import os
import re
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pydrake.solvers import (
    CommonSolverOption,
    IpoptSolver,
    MathematicalProgram,
    MathematicalProgramResult,
    SnoptSolver,
)
from pydrake.solvers import SolverOptions as DrakeSolverOptions

from systems.errors import ParameterError, SolverFailedError
from systems.trajopt.options import (
    CollocationOptions,
    MethodOptions,
    MultipleShootingOptions,
    OrthogonalCollocationOptions,
    SingleShootingOptions,
    SolverOptions,
)
from systems.trajopt.problem import TrajectoryProblem
from systems.trajopt.reference import Reference
from systems.trajopt.replay import with_replay

_log = logging.getLogger(__name__)

_SNOPT_ITERATIONS = re.compile(r"No\. of major iterations\s+(\d+)")
_IPOPT_ITERATIONS = re.compile(r"Number of Iterations\.*:\s*(\d+)")


@dataclass(frozen=True)
class SolverOutcome:
    """What one NLP solve returned (the result and our bookkeeping of it)."""

    result: MathematicalProgramResult
    solver: str
    status: str
    iterations: int
    solve_s: float


def _drake_options(options: SolverOptions, log_path: str | None):
    drake_options = DrakeSolverOptions()
    if options.solver == "snopt":
        sid = SnoptSolver.id()
        drake_options.SetOption(sid, "Major feasibility tolerance", options.feasibility_tolerance)
        drake_options.SetOption(sid, "Major optimality tolerance", options.optimality_tolerance)
        drake_options.SetOption(sid, "Major iterations limit", int(options.max_iterations))
        drake_options.SetOption(sid, "Major step limit", options.snopt_major_step_limit)
        if options.snopt_full_hessian:
            drake_options.SetOption(sid, "Hessian full memory", "")
        if log_path is not None:
            # Drake opens SNOPT's print file only through the common option.
            drake_options.SetOption(CommonSolverOption.kPrintFileName, log_path)
        return SnoptSolver(), drake_options
    sid = IpoptSolver.id()
    drake_options.SetOption(sid, "tol", options.optimality_tolerance)
    drake_options.SetOption(sid, "constr_viol_tol", options.feasibility_tolerance)
    drake_options.SetOption(sid, "max_iter", int(options.max_iterations))
    drake_options.SetOption(sid, "print_level", 0)
    if log_path is not None:
        drake_options.SetOption(sid, "output_file", log_path)
        drake_options.SetOption(sid, "file_print_level", 3)
    return IpoptSolver(), drake_options


def _status(result: MathematicalProgramResult, solver: str) -> str:
    details = result.get_solver_details()
    if solver == "snopt":
        return f"{result.get_solution_result().name} (SNOPT info {details.info})"
    return f"{result.get_solution_result().name} (IPOPT {details.ConvertStatusToString()})"


def _iterations(log_path: str | None, solver: str) -> int:
    if log_path is None or not os.path.exists(log_path):
        return -1
    with open(log_path, errors="replace") as f:
        text = f.read()
    pattern = _SNOPT_ITERATIONS if solver == "snopt" else _IPOPT_ITERATIONS
    found = pattern.findall(text)
    return int(found[-1]) if found else -1


def solve_program(
    prog: MathematicalProgram, initial_guess: np.ndarray, options: SolverOptions, what: str
) -> SolverOutcome:
    """Solve ``prog`` from ``initial_guess``; raise SolverFailedError unless it succeeds.

    The error carries the solver status and the descriptions of the
    constraints violated by more than the feasibility tolerance at the
    returned point (``MathematicalProgramResult.GetInfeasibleConstraintNames``).
    """
    with tempfile.TemporaryDirectory(prefix="trajopt_") as tmp:
        log_path = os.path.join(tmp, "solver.log") if options.count_iterations else None
        solver, drake_options = _drake_options(options, log_path)
        start = time.perf_counter()
        result = solver.Solve(prog, initial_guess, drake_options)
        solve_s = time.perf_counter() - start
        iterations = _iterations(log_path, options.solver)
    status = _status(result, options.solver)
    if not result.is_success():
        tolerance = max(10 * options.feasibility_tolerance, 1e-6)
        violated = tuple(result.GetInfeasibleConstraintNames(prog, tolerance))
        shown = ", ".join(violated[:12]) + (" ..." if len(violated) > 12 else "")
        raise SolverFailedError(
            f"{what}: {options.solver} did not find a solution: {status}; "
            f"{len(violated)} constraint(s) violated by more than {tolerance:.0e}"
            + (f": {shown}" if violated else "")
            + ". Check that the problem is feasible (input bounds, t_f bounds, goal), "
            "or give a better initial guess.",
            status=status,
            violated=violated,
        )
    _log.debug("%s: %s in %.1f ms, %d iterations", what, status, 1e3 * solve_s, iterations)
    return SolverOutcome(result, options.solver, status, iterations, solve_s)


def assemble_reference(
    problem: TrajectoryProblem,
    method: str,
    knots: tuple[np.ndarray, np.ndarray, np.ndarray],
    input_interpolation: str,
    outcome: SolverOutcome,
    build_s: float,
    max_defect: float,
) -> Reference:
    """The Reference from solved knots (times, states (n, K), inputs (m, K)), replayed.

    Knot derivatives are the dynamics f(x_k, u_k), so x_ref(t) is the cubic
    Hermite spline Drake's collocation reconstructs.
    """
    times, states, inputs = knots
    derivatives = np.column_stack(
        [problem.plant.f(states[:, k], inputs[:, k]) for k in range(times.size)]
    )
    left = np.zeros((0, 0))
    if input_interpolation == "zoh":
        # A held input jumps at the knots: the slope arriving from the left uses u_{k-1}.
        left = np.column_stack([derivatives[:, 0]] + [
            problem.plant.f(states[:, k], inputs[:, k - 1]) for k in range(1, times.size)])
    goal = problem.goal_state if problem.goal_state is not None else states[:, -1]
    reference = Reference(
        times=times, states=states, state_derivatives=derivatives, inputs=inputs,
        input_interpolation=input_interpolation, method=method, solver=outcome.solver,
        status=outcome.status, iterations=outcome.iterations,
        cost=float(outcome.result.get_optimal_cost()), build_s=build_s,
        solve_s=outcome.solve_s, max_defect=max_defect, goal=goal,
        left_state_derivatives=left,
    )
    return with_replay(reference, problem.plant)


def solve_trajectory(
    problem: TrajectoryProblem, options: MethodOptions | None = None,
    guess: Reference | None = None,
) -> Reference:
    """Solve ``problem`` by the method that ``options`` selects (default: collocation, SNOPT).

    Parameters
    ----------
    problem : TrajectoryProblem
    options : CollocationOptions | OrthogonalCollocationOptions |
        MultipleShootingOptions | SingleShootingOptions
    guess : Reference, optional
        Initial guess or warm start, resampled onto the method's grid; default
        the straight line from the start to the goal (``guess.straight_line``).

    Raises
    ------
    SolverFailedError
        The solver did not succeed (status and violated constraints attached).
    """
    # The method modules import this one, hence the imports here.
    options = CollocationOptions() if options is None else options
    if isinstance(options, CollocationOptions):
        from systems.trajopt.collocation import solve_collocation

        return solve_collocation(problem, options, guess)
    if isinstance(options, OrthogonalCollocationOptions):
        from systems.trajopt.orthogonal import solve_orthogonal_collocation

        return solve_orthogonal_collocation(problem, options, guess)
    if isinstance(options, MultipleShootingOptions):
        from systems.trajopt.shooting import solve_multiple_shooting

        return solve_multiple_shooting(problem, options, guess)
    if isinstance(options, SingleShootingOptions):
        from systems.trajopt.single_shooting import solve_single_shooting

        return solve_single_shooting(problem, options, guess)
    raise ParameterError(
        f"solve_trajectory: options must be one of CollocationOptions, "
        f"OrthogonalCollocationOptions, MultipleShootingOptions, SingleShootingOptions; got "
        f"{type(options).__name__}"
    )


# -- building blocks shared by the methods written on MathematicalProgram ---------------------


def add_final_time(prog: MathematicalProgram, problem: TrajectoryProblem):
    """t_f as an Expression: a constant when fixed, else a variable in bounds with cost w t_f."""
    if not problem.free_final_time:
        return problem.final_time, None
    t_f = prog.NewContinuousVariables(1, "t_f")[0]
    prog.AddBoundingBoxConstraint(problem.t_f_lower, problem.t_f_upper, t_f
                                  ).evaluator().set_description("final time bounds")
    if problem.time_weight > 0:
        prog.AddLinearCost(problem.time_weight * t_f)
    return t_f, t_f


def add_box(prog: MathematicalProgram, box, variables, description: str) -> None:
    """A bounding-box constraint, skipped when the box is unbounded."""
    if np.all(np.isinf(box.lower)) and np.all(np.isinf(box.upper)):
        return
    prog.AddBoundingBoxConstraint(box.lower, box.upper, variables
                                  ).evaluator().set_description(description)


def timed_build[T](build: Callable[[], T]) -> tuple[T, float]:
    """(build(), wall seconds): a method's program construction, timed apart from the solve.

    numpy reports stale floating-point flags after object-array (Expression) loops
    as warnings; they say nothing about these values and are silenced here.
    """
    start = time.perf_counter()
    with np.errstate(invalid="ignore"):
        program = build()
    return program, time.perf_counter() - start


def add_final_input(prog: MathematicalProgram, problem: TrajectoryProblem, u_last) -> None:
    """u(t_f) = u_f on the last input variables, if the problem asks for it."""
    if problem.final_input is not None:
        prog.AddBoundingBoxConstraint(problem.final_input, problem.final_input, u_last
                                      ).evaluator().set_description("final input")


def add_path_constraints(prog: MathematicalProgram, problem: TrajectoryProblem, x, u,
                         label: str) -> None:
    """h(x, u) >= 0 for each path constraint, on Expressions of the decision variables."""
    for c in problem.path_constraints:
        for i, h in enumerate(c.evaluate(x, u)):
            prog.AddConstraint(h, 0.0, np.inf).evaluator().set_description(
                f"{c.name}[{i}] [{label}]")


def max_equality_residual(result: MathematicalProgramResult, bindings) -> float:
    """Largest |g(z) - b| over equality-constraint bindings (the dynamics defects)."""
    worst = 0.0
    for binding in bindings:
        value = np.asarray(result.EvalBinding(binding), dtype=float)
        target = binding.evaluator().lower_bound()
        worst = max(worst, float(np.max(np.abs(value - target))))
    return worst
