"""Building blocks shared by every transcription: bounds, t_f, the NLP solve, the Reference.

The transcriptions (hermite_simpson_collocation, direct_collocation_check, orthogonal,
multiple_shooting, single_shooting) import this module; :mod:`systems.trajopt.solve`
imports the transcriptions.
Nothing here imports a method, so there is no import cycle.

:func:`solve_program` runs SNOPT or IPOPT and classifies the outcome
(:func:`solver_verdict`): a clean success is ``"solved"``; SNOPT info 3
("requested accuracy could not be achieved") and IPOPT's "Stop at acceptable
point" are ``"acceptable"``, never silently a success; anything else raises
:class:`SolverFailedError` with the violated constraints.
"""

from __future__ import annotations

import logging
import os
import re
import signal
import tempfile
import threading
import time
from collections.abc import Callable
from contextlib import contextmanager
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
from systems.trajopt.options import SolverOptions
from systems.trajopt.problem import TrajectoryProblem
from systems.trajopt.quality import assess
from systems.trajopt.reference import Reference
from systems.trajopt.replay import replay
from systems.trajopt.sparse_constraint import CLOCK, TimeLimitReached

_log = logging.getLogger(__name__)

_SNOPT_ITERATIONS = re.compile(r"No\. of major iterations\s+(\d+)")
_IPOPT_ITERATIONS = re.compile(r"Number of Iterations\.*:\s*(\d+)")

SNOPT_SOLVED_INFO = (1,)
"""SNOPT info 1: optimality and feasibility conditions satisfied."""
SNOPT_ACCEPTABLE_INFO = (3,)
"""SNOPT info 3: requested accuracy could not be achieved (feasible, optimality not certified)."""
IPOPT_SOLVED = ("Success",)
IPOPT_ACCEPTABLE = ("Stop at acceptable point",)


@dataclass(frozen=True)
class SolverOutcome:
    """What one NLP solve returned (the result and our bookkeeping of it).

    ``verdict`` is ``"solved"`` or ``"acceptable"`` (see :func:`solver_verdict`).
    """

    result: MathematicalProgramResult
    solver: str
    status: str
    verdict: str
    iterations: int
    solve_s: float
    evaluations: int = -1
    evaluation_s: float = float("nan")


def _drake_options(options: SolverOptions, log_path: str | None, num_variables: int):
    drake_options = DrakeSolverOptions()
    if options.solver == "snopt":
        sid = SnoptSolver.id()
        drake_options.SetOption(sid, "Major feasibility tolerance", options.feasibility_tolerance)
        drake_options.SetOption(sid, "Major optimality tolerance", options.optimality_tolerance)
        drake_options.SetOption(sid, "Major iterations limit", int(options.max_iterations))
        drake_options.SetOption(sid, "Iterations limit", int(50 * options.max_iterations))
        drake_options.SetOption(sid, "Major step limit", options.snopt_major_step_limit)
        if options.full_hessian(num_variables):
            drake_options.SetOption(sid, "Hessian full memory", "")
        else:
            drake_options.SetOption(sid, "Hessian limited memory", "")
        if log_path is not None:
            # Drake opens SNOPT's print file only through the common option.
            drake_options.SetOption(CommonSolverOption.kPrintFileName, log_path)
        return SnoptSolver(), drake_options
    sid = IpoptSolver.id()
    drake_options.SetOption(sid, "tol", options.optimality_tolerance)
    drake_options.SetOption(sid, "constr_viol_tol", options.feasibility_tolerance)
    drake_options.SetOption(sid, "max_iter", int(options.max_iterations))
    drake_options.SetOption(sid, "print_level", 0)
    if options.time_limit_s is not None:
        drake_options.SetOption(sid, "max_wall_time", float(options.time_limit_s))
    if log_path is not None:
        drake_options.SetOption(sid, "output_file", log_path)
        drake_options.SetOption(sid, "file_print_level", 3)
    return IpoptSolver(), drake_options


def _status(result: MathematicalProgramResult, solver: str) -> str:
    details = result.get_solver_details()
    if solver == "snopt":
        return f"{result.get_solution_result().name} (SNOPT info {details.info})"
    return f"{result.get_solution_result().name} (IPOPT {details.ConvertStatusToString()})"


def solver_verdict(result: MathematicalProgramResult, solver: str) -> str:
    """``"solved"``, ``"acceptable"`` or ``"failed"`` from the solver's own exit code.

    Drake reports SNOPT info 3 and IPOPT's acceptable point as kSolutionFound;
    they are ``"acceptable"`` here: the point is feasible to tolerance but its
    optimality is not certified.
    """
    if not result.is_success():
        return "failed"
    details = result.get_solver_details()
    if solver == "snopt":
        info = int(details.info)
        return ("solved" if info in SNOPT_SOLVED_INFO else
                "acceptable" if info in SNOPT_ACCEPTABLE_INFO else "failed")
    text = details.ConvertStatusToString()
    return "solved" if text in IPOPT_SOLVED else "acceptable" if text in IPOPT_ACCEPTABLE \
        else "failed"


def _iterations(log_path: str | None, solver: str) -> int:
    if log_path is None or not os.path.exists(log_path):
        return -1
    with open(log_path, errors="replace") as f:
        text = f.read()
    pattern = _SNOPT_ITERATIONS if solver == "snopt" else _IPOPT_ITERATIONS
    found = pattern.findall(text)
    return int(found[-1]) if found else -1


class _Interrupt:
    """Records a SIGINT during a solve (the handler still raises KeyboardInterrupt)."""

    def __init__(self):
        self.requested = False

    def __call__(self, signum, frame):
        self.requested = True
        raise KeyboardInterrupt


@contextmanager
def _interruptible():
    """Ctrl-C stops the solve at its next Python callback and surfaces as KeyboardInterrupt.

    Python handles signals between bytecodes, i.e. in the transcriptions'
    numpy callbacks; SNOPT's Drake wrapper reports the exception as a
    RuntimeError, which is turned back into KeyboardInterrupt here.
    """
    interrupt = _Interrupt()
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, interrupt) if main else None
    try:
        yield interrupt
    except RuntimeError:
        if interrupt.requested:
            raise KeyboardInterrupt("trajectory optimization interrupted") from None
        raise
    finally:
        if main:
            signal.signal(signal.SIGINT, previous)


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
        solver, drake_options = _drake_options(options, log_path, prog.num_vars())
        calls, seconds = CLOCK.read()
        start = time.perf_counter()
        budget = options.time_limit_s
        CLOCK.deadline = float("inf") if budget is None else start + budget
        try:
            with _interruptible():
                result = solver.Solve(prog, initial_guess, drake_options)
        except (TimeLimitReached, RuntimeError) as error:
            # SNOPT's wrapper reports the callback's exception as a RuntimeError naming it
            if not (isinstance(error, TimeLimitReached) or "TimeLimitReached" in str(error)):
                raise
            raise SolverFailedError(
                f"{what}: stopped after {time.perf_counter() - start:.1f} s, past "
                f"SolverOptions.time_limit_s = {budget} ({type(error).__name__}); raise the "
                "limit, or give a better guess", status="time limit") from None
        finally:
            CLOCK.deadline = float("inf")
        solve_s = time.perf_counter() - start
        evaluations, evaluation_s = CLOCK.calls - calls, CLOCK.seconds - seconds
        iterations = _iterations(log_path, options.solver)
    status = _status(result, options.solver)
    verdict = solver_verdict(result, options.solver)
    if verdict == "failed":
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
    if verdict == "acceptable":
        _log.warning("%s: %s is not a clean success (accuracy not certified)", what, status)
    _log.debug("%s: %s in %.1f ms, %d iterations", what, status, 1e3 * solve_s, iterations)
    return SolverOutcome(result, options.solver, status, verdict, iterations, solve_s,
                         evaluations, evaluation_s)


@dataclass(frozen=True)
class Knots:
    """Solved knots: times (K,), states (n, K), inputs (m, K), and how u is interpolated."""

    times: np.ndarray
    states: np.ndarray
    inputs: np.ndarray
    input_interpolation: str


def assemble_reference(
    problem: TrajectoryProblem, method: str, knots: Knots, outcome: SolverOutcome,
    build_s: float, max_defect: float, options: SolverOptions,
) -> Reference:
    """The Reference from solved knots, replayed, path-checked and given its quality verdict.

    Knot derivatives are the dynamics f(x_k, u_k), so x_ref(t) is the cubic
    Hermite spline Drake's collocation reconstructs.
    """
    times, states, inputs = knots.times, knots.states, knots.inputs
    f = problem.plant.f_batch
    derivatives = f(states.T, inputs.T).T
    left = np.zeros((0, 0))
    if knots.input_interpolation == "zoh":
        # A held input jumps at the knots: the slope arriving from the left uses u_{k-1}.
        previous = np.column_stack([inputs[:, :1], inputs[:, :-1]])
        left = f(states.T, previous.T).T
    goal = problem.goal_state if problem.goal_state is not None else states[:, -1]
    reference = Reference(
        times=times, states=states, state_derivatives=derivatives, inputs=inputs,
        input_interpolation=knots.input_interpolation, method=method, solver=outcome.solver,
        status=outcome.status, iterations=outcome.iterations,
        cost=float(outcome.result.get_optimal_cost()), build_s=build_s,
        solve_s=outcome.solve_s, max_defect=max_defect, goal=goal,
        left_state_derivatives=left, num_segments=problem.num_segments,
        plant_identity=problem.plant.identity(), evaluations=outcome.evaluations,
        evaluation_s=outcome.evaluation_s,
    )
    replayed = replay(reference, problem.plant)
    reference = reference.with_diagnostics(replay_final_error=replayed.final_error,
                                           replay_max_deviation=replayed.max_deviation)
    return assess(reference, problem, outcome.verdict, options, replayed)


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


@contextmanager
def _quiet_drake():
    """Drake warns that it cannot classify the Hessian of a quadratic path constraint (an
    obstacle's |p - c|^2 - r^2 >= 0 is nonconvex on purpose); the warning says nothing."""
    drake_log = logging.getLogger("drake")
    level = drake_log.level
    drake_log.setLevel(logging.ERROR)
    try:
        yield
    finally:
        drake_log.setLevel(level)


def add_path_constraints(prog: MathematicalProgram, problem: TrajectoryProblem, x, u,
                         label: str) -> None:
    """h(x, u) >= 0 for each path constraint, on Expressions of the decision variables."""
    with _quiet_drake():
        for c in problem.path_constraints:
            for i, h in enumerate(c.evaluate(x, u)):
                prog.AddConstraint(h, c.margin, np.inf).evaluator().set_description(
                    f"{c.name}[{i}] [{label}]")


def max_equality_residual(result: MathematicalProgramResult, bindings) -> float:
    """Largest |g(z) - b| over equality-constraint bindings (the dynamics defects)."""
    worst = 0.0
    for binding in bindings:
        value = np.asarray(result.EvalBinding(binding), dtype=float)
        target = binding.evaluator().lower_bound()
        worst = max(worst, float(np.max(np.abs(value - target))))
    return worst


FULL_HESSIAN_MEMORY_BYTES = 2 * 2**30
"""Largest dense quasi-Newton Hessian (8 bytes x variables^2) a solve may ask SNOPT for."""


def check_size(num_variables: int, num_constraints: int, options: SolverOptions,
               what: str) -> None:
    """Refuse, before building, a program larger than the options allow, saying its cost.

    Raises
    ------
    ParameterError
        More than ``options.max_variables`` decision variables, or a full-memory
        SNOPT Hessian above :data:`FULL_HESSIAN_MEMORY_BYTES`.
    """
    hessian_bytes = 8 * num_variables**2
    size = (f"{what}: {num_variables} decision variables and {num_constraints} dynamics "
            f"constraints")
    if num_variables > options.max_variables:
        raise ParameterError(
            f"{size} exceed SolverOptions.max_variables = {options.max_variables} (each "
            "iteration's cost grows with the size, and a dense quasi-Newton Hessian would take "
            f"{hessian_bytes / 2**30:.1f} GiB); use fewer segments (refine_mesh grows N only "
            "as far as the accuracy needs), or raise max_variables")
    if options.solver == "snopt" and options.full_hessian(num_variables) \
            and hessian_bytes > FULL_HESSIAN_MEMORY_BYTES:
        raise ParameterError(
            f"{size}: a full-memory SNOPT Hessian would take {hessian_bytes / 2**30:.1f} GiB "
            f"(limit {FULL_HESSIAN_MEMORY_BYTES / 2**30:.0f} GiB); use "
            "SolverOptions(hessian='limited') or 'auto'")
    _log.debug("%s", size)


def initial_guess(prog: MathematicalProgram) -> np.ndarray:
    """The program's initial guess, refusing NaN (an unset variable would start at NaN)."""
    guess = prog.GetInitialGuess(prog.decision_variables())
    bad = ~np.isfinite(guess)
    if np.any(bad):
        names = [prog.decision_variables()[i].get_name() for i in np.flatnonzero(bad)[:6]]
        raise ParameterError(f"initial guess has NaN or inf for {names}; every decision "
                             "variable needs a finite guess")
    return guess
