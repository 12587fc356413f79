"""Options of the trajectory-optimization methods: frozen, typed, validated on construction.

One options class per method (Drake's ``...Options`` style), each holding the
shared :class:`SolverOptions`. Unknown field names raise ``TypeError`` from the
dataclass constructor, naming the field; wrong types and values raise the
typed errors of :mod:`systems.validation`, naming the field and the value.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from systems.errors import ParameterError, ParameterTypeError
from systems.validation import instance_of, one_of, positive_integer, positive_real, real

SOLVER_NAMES = ("snopt", "ipopt")
"""NLP solvers shipped in the Drake wheel; SNOPT is the default."""

COLLOCATION_POINTS = ("legendre", "radau")
"""Legendre-Gauss (interior points) or Radau IIA (right end point included)."""

MAX_COLLOCATION_DEGREE = 5

HESSIANS = ("auto", "full", "limited")
"""SNOPT's quasi-Newton Hessian: dense ("Hessian full memory"), limited-memory, or chosen
by the number of decision variables (:data:`FULL_HESSIAN_MAX_VARIABLES`)."""

FULL_HESSIAN_MAX_VARIABLES = 150
"""``hessian="auto"`` takes SNOPT's full-memory Hessian up to this many variables.

Full memory takes fewer major iterations on small programs, but its dense reduced-Hessian
algebra makes each iteration cost O(variables^2), so above this size limited memory wins
(the threshold is measured in studies.bench.trajopt: pendulum N = 20 below it, cart-pole
N = 40 above)."""

COLLOCATION_DERIVATIVES = ("generated", "drake")
"""Hermite-Simpson: our transcription with numpy derivatives generated from the plant's
symbolic form (all segments in one call), or Drake's DirectCollocation (a cross-check)."""

ORTHOGONAL_DERIVATIVES = ("generated", "symbolic")
"""Orthogonal collocation: generated numpy derivatives for all segments at once, or one
Drake Expression constraint per collocation point (differentiated by Drake in C++)."""

SHOOTING_DERIVATIVES = ("generated", "autodiff")
"""Multiple shooting: derivatives of the RK4 flow propagated for all segments at once from
the generated Jacobians of f (exact), or RK4 on Drake AutoDiffXd per segment. There are no
symbolic defects: each RK4 stage substitutes the previous one into f, so the nested
Expressions grow exponentially with the substeps and are too slow to build."""

METHOD_NAMES = ("collocation", "orthogonal", "multiple_shooting", "single_shooting")
"""``Reference.method`` of each method; orthogonal collocation adds its points and degree
(``orthogonal_legendre_D3``)."""


@dataclass(frozen=True)
class SolverOptions:
    """The NLP solver, its stopping tolerances, and the acceptance of the result.

    Attributes
    ----------
    solver : str
        One of :data:`SOLVER_NAMES`.
    feasibility_tolerance : float
        SNOPT "Major feasibility tolerance" / IPOPT "constr_viol_tol" (and
        the bound used to declare a returned point infeasible).
    optimality_tolerance : float
        SNOPT "Major optimality tolerance" / IPOPT "tol".
    max_iterations : int
        SNOPT "Major iterations limit" / IPOPT "max_iter".
    hessian : str
        One of :data:`HESSIANS` (SNOPT only; IPOPT through Drake always uses
        its limited-memory BFGS, Drake passes it no Hessian).
    snopt_major_step_limit : float
        SNOPT "Major step limit" (its default is 2): the largest first line
        search step, relative to the size of the variables.
    count_iterations : bool
        Neither Drake's SnoptSolverDetails nor IpoptSolverDetails exposes the
        iteration count; when True the solver writes its log to a temporary
        file and the count is parsed from it (costs a little solve time).
        When False, ``Reference.iterations`` is -1 ("not measured").
    time_limit_s : float, optional
        Wall-clock budget of one solve: the transcriptions' callbacks stop the
        solve once it is spent (and IPOPT's "max_wall_time"); the solve then
        raises SolverFailedError with status "time limit". Drake's own
        DirectCollocation (``CollocationOptions(derivatives="drake")``) has no
        Python callback to stop it.
    max_variables : int
        Size guard: a program with more decision variables is refused before
        it is built, with its size and the fix in the message.
    replay_tolerance, replay_failure : float
        Quality verdict of the result (:mod:`systems.trajopt.quality`): the
        open-loop replay error is "solved" up to ``replay_tolerance`` x the
        state range of the reference, "acceptable" up to ``replay_failure`` x
        it, "failed" beyond.
    """

    solver: str = "snopt"
    feasibility_tolerance: float = 1e-8
    optimality_tolerance: float = 1e-6
    max_iterations: int = 1000
    hessian: str = "auto"
    snopt_major_step_limit: float = 2.0
    count_iterations: bool = True
    time_limit_s: float | None = None
    max_variables: int = 50_000
    replay_tolerance: float = 0.02
    replay_failure: float = 0.2

    def __post_init__(self):
        one_of(self.solver, "SolverOptions.solver", SOLVER_NAMES)
        one_of(self.hessian, "SolverOptions.hessian", HESSIANS)
        set_ = object.__setattr__
        for name in ("feasibility_tolerance", "optimality_tolerance", "snopt_major_step_limit"):
            set_(self, name, positive_real(getattr(self, name), f"SolverOptions.{name}"))
        set_(self, "max_iterations",
             positive_integer(self.max_iterations, "SolverOptions.max_iterations"))
        set_(self, "max_variables",
             positive_integer(self.max_variables, "SolverOptions.max_variables"))
        instance_of(self.count_iterations, "SolverOptions.count_iterations", bool)
        if self.time_limit_s is not None:
            set_(self, "time_limit_s", positive_real(self.time_limit_s,
                                                     "SolverOptions.time_limit_s"))
        set_(self, "replay_tolerance", real(self.replay_tolerance,
             "SolverOptions.replay_tolerance", lower=0.0, lower_open=True))
        set_(self, "replay_failure", real(self.replay_failure, "SolverOptions.replay_failure",
             lower=self.replay_tolerance,
             fix="replay_failure must be >= replay_tolerance"))

    def full_hessian(self, num_variables: int) -> bool:
        """Whether SNOPT gets "Hessian full memory" for a program of this size."""
        if self.hessian == "auto":
            return num_variables <= FULL_HESSIAN_MAX_VARIABLES
        return self.hessian == "full"


def _solver(value, owner: str) -> SolverOptions:
    return instance_of(value, f"{owner}.solver", SolverOptions,
                       fix=f"pass {owner}(solver=SolverOptions(solver=...)), e.g. "
                           "SolverOptions(solver='ipopt')")


@dataclass(frozen=True)
class CollocationOptions:
    """Hermite-Simpson collocation: cubic state, first-order-hold input.

    Attributes
    ----------
    derivatives : str
        One of :data:`COLLOCATION_DERIVATIVES`.
    midpoint_input : bool
        The separated form (OptimTraj's): the input at each segment midpoint is a
        decision variable, the input quadratic on each segment
        (:mod:`systems.trajopt.hermite_simpson_collocation`); default the first-order hold of
        Drake's DirectCollocation.
    solver : SolverOptions
    """

    solver: SolverOptions = field(default_factory=SolverOptions)
    derivatives: str = "generated"
    midpoint_input: bool = False

    def __post_init__(self):
        _solver(self.solver, "CollocationOptions")
        one_of(self.derivatives, "CollocationOptions.derivatives", COLLOCATION_DERIVATIVES)
        instance_of(self.midpoint_input, "CollocationOptions.midpoint_input", bool)
        if self.midpoint_input and self.derivatives == "drake":
            raise ParameterError("CollocationOptions: Drake's DirectCollocation has no midpoint "
                                 "input; use derivatives='generated' with midpoint_input=True")


@dataclass(frozen=True)
class OrthogonalCollocationOptions:
    """Orthogonal collocation of degree D on each segment (paper eq. 2.2.4).

    Attributes
    ----------
    degree : int
        D, the number of collocation points per segment, 1..5 (paper: 3).
    points : str
        ``"legendre"`` (Legendre-Gauss) or ``"radau"`` (Radau IIA).
    derivatives : str
        One of :data:`ORTHOGONAL_DERIVATIVES`; both give the same iterates.
    """

    degree: int = 3
    points: str = "legendre"
    derivatives: str = "generated"
    solver: SolverOptions = field(default_factory=SolverOptions)

    def __post_init__(self):
        degree = positive_integer(self.degree, "OrthogonalCollocationOptions.degree",
                                  upper=MAX_COLLOCATION_DEGREE)
        object.__setattr__(self, "degree", degree)
        one_of(self.derivatives, "OrthogonalCollocationOptions.derivatives",
               ORTHOGONAL_DERIVATIVES)
        one_of(self.points, "OrthogonalCollocationOptions.points", COLLOCATION_POINTS)
        _solver(self.solver, "OrthogonalCollocationOptions")


@dataclass(frozen=True)
class MultipleShootingOptions:
    """Direct multiple shooting (paper eq. 2.2.8) with RK4 substeps per segment.

    Attributes
    ----------
    substeps : int
        RK4 steps per segment.
    derivatives : str
        One of :data:`SHOOTING_DERIVATIVES`.
    solver : SolverOptions
        By default with SNOPT's major step limit 0.5: the RK4 flow is strongly
        nonlinear in the knots, and SNOPT's default limit 2 takes long steps that
        the next iterations undo (on the free-t_f 3-state problem, N = 20, several
        times more major iterations to the same optimum).
    """

    substeps: int = 4
    derivatives: str = "generated"
    solver: SolverOptions = field(
        default_factory=lambda: SolverOptions(snopt_major_step_limit=0.5))

    def __post_init__(self):
        object.__setattr__(self, "substeps", positive_integer(
            self.substeps, "MultipleShootingOptions.substeps"))
        one_of(self.derivatives, "MultipleShootingOptions.derivatives", SHOOTING_DERIVATIVES)
        _solver(self.solver, "MultipleShootingOptions")


def _single_shooting_solver() -> SolverOptions:
    return SolverOptions(hessian="limited")


@dataclass(frozen=True)
class SingleShootingOptions:
    """Direct single shooting (paper eq. 2.2.2): inputs only, RK4 substeps per segment.

    The default solver takes SNOPT's limited-memory Hessian although the program is
    small: every knot depends on every earlier input, so the Lagrangian's Hessian is
    dense and ill-conditioned, and the full-memory BFGS on it stalls (on the pendulum
    problems, warm-started from collocation with small input perturbations, full memory
    hit the iteration limit where limited memory converged, in fewer iterations)."""

    substeps: int = 4
    solver: SolverOptions = field(default_factory=_single_shooting_solver)

    def __post_init__(self):
        object.__setattr__(self, "substeps", positive_integer(
            self.substeps, "SingleShootingOptions.substeps"))
        _solver(self.solver, "SingleShootingOptions")


MethodOptions = (
    CollocationOptions | OrthogonalCollocationOptions | MultipleShootingOptions
    | SingleShootingOptions
)


def check_method_options(options) -> None:
    """Raise ParameterTypeError unless ``options`` is one of the method options classes."""
    if not isinstance(options, CollocationOptions | OrthogonalCollocationOptions
                      | MultipleShootingOptions | SingleShootingOptions):
        raise ParameterTypeError(
            "solve_trajectory: options must be one of CollocationOptions, "
            "OrthogonalCollocationOptions, MultipleShootingOptions, SingleShootingOptions; got "
            f"{type(options).__name__}")
