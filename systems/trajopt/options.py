"""Options of the trajectory-optimization methods: frozen, typed, validated on construction.

One options class per method (Drake's ``...Options`` style), each holding the
shared :class:`SolverOptions`. Unknown field names raise ``TypeError`` from the
dataclass constructor, naming the field.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from systems.errors import ParameterError

SOLVER_NAMES = ("snopt", "ipopt")
"""NLP solvers shipped in the Drake wheel; SNOPT is the default (about 4x faster here)."""

COLLOCATION_POINTS = ("legendre", "radau")
"""Legendre-Gauss (interior points) or Radau IIA (right end point included)."""

MAX_COLLOCATION_DEGREE = 5

COLLOCATION_DERIVATIVES = ("symbolic", "vectorized")

SHOOTING_DERIVATIVES = ("vectorized", "autodiff")
"""How multiple shooting differentiates its RK4 defects (both exact, forward mode):
``"vectorized"`` propagates derivatives through RK4 for all segments at once in
numpy; ``"autodiff"`` runs RK4 on Drake AutoDiffXd per segment. Symbolic
defects were measured and dropped: with 2 RK4 substeps per segment, building
the nested Expressions took 15 s (pendulum, N = 20)."""

METHOD_NAMES = ("collocation", "orthogonal", "multiple_shooting", "single_shooting")


def _check_positive(owner: str, name: str, value, integer: bool = False) -> None:
    if integer and (isinstance(value, bool) or int(value) != value):
        raise ParameterError(f"{owner}.{name} must be an integer, got {value!r}")
    if not value > 0:
        raise ParameterError(f"{owner}.{name} must be > 0, got {value!r}")


@dataclass(frozen=True)
class SolverOptions:
    """The NLP solver and its stopping tolerances.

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
    snopt_full_hessian : bool
        SNOPT "Hessian full memory" (a dense quasi-Newton Hessian). SNOPT
        defaults to limited memory above 75 nonlinear variables; on the
        free-t_f pendulum swing-up (N = 20) full memory takes 71 major
        iterations instead of 332 (51 ms instead of 150 ms).
    snopt_major_step_limit : float
        SNOPT "Major step limit" (its default is 2): the largest first line
        search step, relative to the size of the variables.
    count_iterations : bool
        Neither Drake's SnoptSolverDetails nor IpoptSolverDetails exposes the
        iteration count; when True the solver writes its log to a temporary
        file and the count is parsed from it (costs a little solve time).
        When False, ``Reference.iterations`` is -1 ("not measured").
    """

    solver: str = "snopt"
    feasibility_tolerance: float = 1e-8
    optimality_tolerance: float = 1e-6
    max_iterations: int = 1000
    snopt_full_hessian: bool = True
    snopt_major_step_limit: float = 2.0
    count_iterations: bool = True

    def __post_init__(self):
        if self.solver not in SOLVER_NAMES:
            raise ParameterError(
                f"SolverOptions.solver must be one of {SOLVER_NAMES}, got {self.solver!r}"
            )
        _check_positive("SolverOptions", "feasibility_tolerance", self.feasibility_tolerance)
        _check_positive("SolverOptions", "optimality_tolerance", self.optimality_tolerance)
        _check_positive("SolverOptions", "max_iterations", self.max_iterations, integer=True)
        _check_positive("SolverOptions", "snopt_major_step_limit", self.snopt_major_step_limit)


@dataclass(frozen=True)
class CollocationOptions:
    """Drake's DirectCollocation (Hermite-Simpson): cubic state, first-order-hold input."""

    solver: SolverOptions = field(default_factory=SolverOptions)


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
        ``"symbolic"`` (one Drake Expression constraint per collocation
        point, differentiated in C++) or ``"vectorized"`` (all defects as one
        constraint, forward-mode derivatives in numpy over all segments). Both
        give identical iterates; symbolic is faster here (pendulum swing-up,
        N = 20, D = 3: 56 ms against 89 ms fixed t_f), since the vectorized
        constraint hands SNOPT one dense block through AutoDiffXd.
    """

    degree: int = 3
    points: str = "legendre"
    derivatives: str = "symbolic"
    solver: SolverOptions = field(default_factory=SolverOptions)

    def __post_init__(self):
        _check_positive("OrthogonalCollocationOptions", "degree", self.degree, integer=True)
        if self.degree > MAX_COLLOCATION_DEGREE:
            raise ParameterError(
                f"OrthogonalCollocationOptions.degree must be in 1..{MAX_COLLOCATION_DEGREE}, "
                f"got {self.degree}"
            )
        if self.derivatives not in COLLOCATION_DERIVATIVES:
            raise ParameterError(
                f"OrthogonalCollocationOptions.derivatives must be one of "
                f"{COLLOCATION_DERIVATIVES}, got {self.derivatives!r}"
            )
        if self.points not in COLLOCATION_POINTS:
            raise ParameterError(
                f"OrthogonalCollocationOptions.points must be one of {COLLOCATION_POINTS}, "
                f"got {self.points!r}"
            )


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
        nonlinear in the knots, and on the free-t_f 3-state problem (N = 20)
        the default limit 2 takes 141 major iterations (370 ms) to the same
        optimum that limit 0.5 reaches in 36 (100 ms); the pendulum problems
        are unaffected.
    """

    substeps: int = 4
    derivatives: str = "vectorized"
    solver: SolverOptions = field(
        default_factory=lambda: SolverOptions(snopt_major_step_limit=0.5))

    def __post_init__(self):
        _check_positive("MultipleShootingOptions", "substeps", self.substeps, integer=True)
        if self.derivatives not in SHOOTING_DERIVATIVES:
            raise ParameterError(
                f"MultipleShootingOptions.derivatives must be one of {SHOOTING_DERIVATIVES}, "
                f"got {self.derivatives!r}"
            )


@dataclass(frozen=True)
class SingleShootingOptions:
    """Direct single shooting (paper eq. 2.2.2): inputs only, RK4 substeps per segment."""

    substeps: int = 4
    solver: SolverOptions = field(default_factory=SolverOptions)

    def __post_init__(self):
        _check_positive("SingleShootingOptions", "substeps", self.substeps, integer=True)


MethodOptions = (
    CollocationOptions | OrthogonalCollocationOptions | MultipleShootingOptions
    | SingleShootingOptions
)
