"""The options of the MPC tracker: sample period, horizon, soft constraints, the QP solver.

Frozen and validated on construction; :func:`systems.mpc.design.design_mpc` reads them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from systems.box import Box
from systems.errors import ParameterError
from systems.trajopt.problem import PathConstraint, TrajectoryProblem
from systems.validation import (
    instance_of,
    nonnegative_real,
    one_of,
    positive_integer,
    positive_real,
    real_array,
)

SOLVERS = ("osqp", "clarabel")
"""The QP solvers that ship with Drake and that the MPC can use."""


@dataclass(frozen=True, eq=False)
class MpcOptions:
    """Options of :func:`~systems.mpc.design.design_mpc`.

    Attributes
    ----------
    sample_period : float
        dt in s: the QP is solved at t = k dt and its first input held for dt.
    horizon : int
        H >= 1 samples predicted.
    state_box : Box, optional
        Soft state bounds; None takes the plant's ``state_box`` (none if it has none).
    deviation_bound : ndarray (n,), optional
        Soft bound |x_i - x_ref,i(t)| <= d_i on the predicted states (a tube around the
        reference, e.g. the abstraction's half-widths delta), beside the state box; None
        (default) or inf entries: no such bound.
    path_constraints : tuple of PathConstraint
        h(x, u) >= margin, linearized along the reference, soft.
    slack_linear_weight, slack_quadratic_weight : float
        Cost rho_1 eps + rho_2 eps^2 of every slack eps >= 0 (per horizon step and
        constraint group; box slack in box half-widths, path slack in units of h). An
        exact penalty needs rho_1 above the constraint's multiplier.
    solver : str
        "clarabel" (interior point) or "osqp" (first order). Clarabel is the default: its
        iteration count hardly depends on the conditioning, where OSQP's grows into the
        hundreds on the cart-pole's weights (R dt against S(t)) even warm-started.
    warm_start : bool
        OSQP only: start each solve from the previous solution shifted by one sample. Drake
        1.58's ``OsqpSolver`` passes OSQP the primal start only (its duals start at zero):
        it cuts the iterations where OSQP needs many (the cart-pole's weights) and changes
        little where it needs few; ``studies.bench.mpc`` measures both in one run. Drake
        1.58's ``ClarabelSolver`` ignores any initial guess (the same iterations and
        solution from any start), so Clarabel is never given one: with Clarabel this
        option has no effect.
    tolerance : float
        Absolute and relative tolerance of the solver.
    max_iterations : int
        Iteration limit of the solver; a step that hits it falls back to the two-stage law.
    """

    sample_period: float
    horizon: int = 20
    state_box: Box | None = None
    deviation_bound: np.ndarray | None = None
    path_constraints: tuple[PathConstraint, ...] = field(default_factory=tuple)
    slack_linear_weight: float = 1e3
    slack_quadratic_weight: float = 1e2
    solver: str = "clarabel"
    warm_start: bool = True
    tolerance: float = 1e-6
    max_iterations: int = 4000

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "sample_period", positive_real(self.sample_period,
                                                  "MpcOptions.sample_period"))
        set_(self, "horizon", positive_integer(self.horizon, "MpcOptions.horizon"))
        if self.state_box is not None:
            instance_of(self.state_box, "MpcOptions.state_box", Box)
        if self.deviation_bound is not None:
            bound = real_array(self.deviation_bound, "MpcOptions.deviation_bound").reshape(-1)
            if np.any(np.isnan(bound)) or np.any(bound <= 0):
                raise ParameterError("MpcOptions.deviation_bound must be > 0 (inf: unbounded) "
                                     f"in every component, got {bound.tolist()}")
            set_(self, "deviation_bound", bound)
        constraints = tuple(self.path_constraints)
        for c in constraints:
            instance_of(c, "MpcOptions.path_constraints[i]", PathConstraint)
        set_(self, "path_constraints", constraints)
        for name in ("slack_linear_weight", "slack_quadratic_weight"):
            set_(self, name, nonnegative_real(getattr(self, name), f"MpcOptions.{name}"))
        if self.slack_linear_weight + self.slack_quadratic_weight <= 0:
            raise ParameterError("MpcOptions: slack_linear_weight + slack_quadratic_weight must "
                                 "be > 0 (a free slack removes the soft constraints)")
        one_of(self.solver, "MpcOptions.solver", SOLVERS)
        instance_of(self.warm_start, "MpcOptions.warm_start", (bool, np.bool_))
        set_(self, "warm_start", bool(self.warm_start))
        set_(self, "tolerance", positive_real(self.tolerance, "MpcOptions.tolerance"))
        set_(self, "max_iterations", positive_integer(self.max_iterations,
                                                     "MpcOptions.max_iterations"))

    @classmethod
    def for_problem(cls, problem: TrajectoryProblem, sample_period: float,
                    horizon: int = 20, **others) -> MpcOptions:
        """The options with ``problem``'s state box and path constraints as soft constraints
        (``path_constraints`` in ``others`` are added to the problem's)."""
        instance_of(problem, "MpcOptions.for_problem problem", TrajectoryProblem)
        added = tuple(others.pop("path_constraints", ()))
        return cls(sample_period=sample_period, horizon=horizon, state_box=problem.state_box,
                   path_constraints=tuple(problem.path_constraints) + added, **others)
