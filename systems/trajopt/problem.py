r"""The trajectory-optimization problem of the paper's eq. (2.1.3), as validated data.

.. math::

    \min_{x(\cdot), u(\cdot), t_f}\; (x(t_f) - x_g)^\top Q_f (x(t_f) - x_g)
        + \int_0^{t_f} u^\top R u + (x - x_g)^\top Q (x - x_g)\,dt + w\,t_f

subject to :math:`\dot x = f(x, u)` (2.1.3b), :math:`x(0) = x_0` or
:math:`x(0) \in I`, :math:`x(t_f) = x_g` or :math:`x(t_f) \in Z`, state and input
boxes (2.2.2c-d), and path constraints :math:`h(x, u) \ge 0` (2.1.3d), e.g. the
avoid set A of the reach-avoid specification (2.1.2) as circular obstacles.
The horizon is N equal segments; t_f is fixed or free in bounds.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from systems.box import Box
from systems.errors import DimensionError, ParameterError, ParameterTypeError
from systems.plants.plant import Plant
from systems.validation import (
    finite_array,
    instance_of,
    integer,
    nonnegative_real,
    positive_integer,
    positive_real,
    real,
)
from systems.weights import validated_positive_definite, validated_positive_semidefinite

MAX_PATH_POINTS = 16
"""Largest ``path_points_per_segment``."""

PathFunction = Callable[[Sequence[Any], Sequence[Any]], Sequence[Any]]
"""h(x, u) -> components that must be >= 0; any scalar type (float, AutoDiffXd, Expression)."""


@dataclass(frozen=True)
class PathConstraint:
    """h(x, u) >= 0 (eq. 2.1.3d), imposed as h >= ``margin`` at the constraint points.

    The transcriptions impose it at their knots (and collocation points, and
    ``TrajectoryProblem.path_points_per_segment`` more points per segment);
    between those points a trajectory can still cut into the set h < 0, by an
    amount the Reference reports (``path_violation``, from a dense sampling of
    h itself, not of h - margin). A ``margin`` at least that large (in the
    units of h) makes h >= 0 hold between the points too.
    """

    name: str
    function: PathFunction
    size: int = 1
    margin: float = 0.0

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise ParameterError("PathConstraint.name must be non-empty (it names violations)")
        if not callable(self.function):
            raise ParameterTypeError(f"PathConstraint.function must be callable h(x, u), got "
                                     f"{type(self.function).__name__}")
        object.__setattr__(self, "size", positive_integer(self.size, "PathConstraint.size"))
        object.__setattr__(self, "margin", nonnegative_real(self.margin,
                                                            "PathConstraint.margin"))

    def evaluate(self, x, u) -> np.ndarray:
        values = np.array(list(self.function(x, u)))
        if values.shape != (self.size,):
            raise DimensionError(
                f"PathConstraint {self.name!r} returned shape {values.shape}, size = {self.size}"
            )
        return values


def circular_obstacle(
    center: Sequence[float], radius: float, state_indices: tuple[int, int] = (0, 1),
    name: str = "obstacle", margin: float = 0.0,
) -> PathConstraint:
    """Keep (x_i, x_j) outside the disc |(x_i, x_j) - center| < radius: h = |.|^2 - r^2 >= 0.

    A cut of depth delta into the disc is h ~ -2 r delta; ``margin`` (units of h) is
    imposed at the constraint points (see :class:`PathConstraint`).
    """
    c = finite_array(center, "circular_obstacle: center", shape=(2,))
    radius = positive_real(radius, "circular_obstacle: radius")
    i, j = state_indices
    outside = OutsideDisc(i, j, float(c[0]), float(c[1]), float(radius) ** 2)
    return PathConstraint(name=name, function=outside, size=1, margin=margin)


@dataclass(frozen=True)
class OutsideDisc:
    """h(x, u) = [(x_i - c_x)^2 + (x_j - c_y)^2 - r^2] of :func:`circular_obstacle`: a module-level
    callable, so that it pickles to worker processes (Monte-Carlo judges, multi-start)."""

    i: int
    j: int
    center_x: float
    center_y: float
    radius_squared: float

    def __call__(self, x, u):
        return [(x[self.i] - self.center_x) ** 2 + (x[self.j] - self.center_y) ** 2
                - self.radius_squared]


def _vector(value, size: int, name: str) -> np.ndarray:
    return finite_array(value, f"TrajectoryProblem.{name}", shape=(size,))


def _weight(value, size: int, name: str, definite: bool) -> np.ndarray:
    """A weight of the cost: None is the zero matrix; the check is systems.weights'."""
    W = np.zeros((size, size)) if value is None else value
    check = validated_positive_definite if definite else validated_positive_semidefinite
    return check(W, size, f"TrajectoryProblem.{name}")


def _unbounded(size: int) -> Box:
    return Box(np.full(size, -np.inf), np.full(size, np.inf))


@dataclass(frozen=True, eq=False)  # array fields: identity, not elementwise, equality
class TrajectoryProblem:
    """A problem of eq. (2.1.3); give exactly one of initial_state / initial_box and
    exactly one of goal_state / goal_box.

    Attributes
    ----------
    plant : Plant
    num_segments : int
        N >= 2 equal segments.
    initial_state, initial_box : x(0) = x_0, or x(0) free in the box I.
    goal_state, goal_box : x(t_f) = x_g, or x(t_f) in the box Z.
    state_box : Box, optional
        Workspace X (eq. 2.2.2c); default the plant's state box, else unbounded.
    input_box : Box, optional
        Input set U (eq. 2.2.2d); default the plant's input box.
    input_weight : (m, m), R > 0; default the identity (integral of u'u).
    state_weight, final_state_weight : (n, n), Q, Q_f >= 0 on x - x_g; default 0.
    final_time : float, optional
        Fixed t_f; when None t_f is free in ``final_time_bounds``.
    final_time_bounds : (float, float)
        Bounds of a free t_f, 0 < lower <= upper.
    time_weight : float
        w >= 0 in the cost term w t_f (free t_f only).
    final_time_guess : float, optional
        t_f of the straight-line guess; default the fixed t_f or the mid-bound.
    path_constraints : tuple of PathConstraint
        h(x, u) >= 0 imposed at every knot (and collocation point).
    path_points_per_segment : int
        P >= 0 more points inside each segment, at fractions j / (P + 1), where
        the path constraints are imposed on the method's own interpolant (the
        cubic Hermite state and first-order-hold input of collocation, the
        collocation polynomial of orthogonal collocation, the RK4 flow of
        multiple shooting). Between constraint points nothing is imposed; the
        Reference reports the largest violation on a dense sampling
        (``Reference.path_violation``).
    final_input : (m,), optional
        u(t_f) = u_f, e.g. the equilibrium input at the goal, so that a tracker's
        law is continuous at t_f (eq. 3.3.6 after eq. 3.3.12). First-order-hold
        methods constrain the last input knot; held-input methods the input of
        the last segment.
    name : str
    """

    plant: Plant
    num_segments: int = 20
    initial_state: np.ndarray | None = None
    goal_state: np.ndarray | None = None
    initial_box: Box | None = None
    goal_box: Box | None = None
    state_box: Box | None = None
    input_box: Box | None = None
    input_weight: np.ndarray | None = None
    state_weight: np.ndarray | None = None
    final_state_weight: np.ndarray | None = None
    final_time: float | None = None
    final_time_bounds: tuple[float, float] = (0.1, 20.0)
    time_weight: float = 0.0
    final_time_guess: float | None = None
    path_constraints: tuple[PathConstraint, ...] = field(default_factory=tuple)
    final_input: np.ndarray | None = None
    name: str = ""
    path_points_per_segment: int = 0

    def __post_init__(self):
        instance_of(self.plant, "TrajectoryProblem.plant", Plant)
        instance_of(self.name, "TrajectoryProblem.name", str)
        for name in ("initial_box", "goal_box", "state_box", "input_box"):
            if getattr(self, name) is not None:
                instance_of(getattr(self, name), f"TrajectoryProblem.{name}", Box)
        n, m = self.plant.n, self.plant.m
        set_ = object.__setattr__
        set_(self, "num_segments", integer(self.num_segments, "TrajectoryProblem.num_segments",
                                           lower=2))
        set_(self, "state_box", self._box(self.state_box, self.plant.state_box, n, "state_box"))
        set_(self, "input_box", self._box(self.input_box, self.plant.input_box, m, "input_box"))
        self._set_endpoints(n)
        R = np.eye(m) if self.input_weight is None else self.input_weight
        set_(self, "input_weight", _weight(R, m, "input_weight", definite=True))
        set_(self, "state_weight", _weight(self.state_weight, n, "state_weight", False))
        set_(self, "final_state_weight",
             _weight(self.final_state_weight, n, "final_state_weight", False))
        self._set_time()
        if self.final_input is not None:
            u_f = _vector(self.final_input, m, "final_input")
            if not self.input_box.contains(u_f):
                raise ParameterError(f"TrajectoryProblem.final_input {u_f.tolist()} lies "
                                     f"outside the input bounds {self.input_box}")
            set_(self, "final_input", u_f)
        set_(self, "path_points_per_segment", integer(
            self.path_points_per_segment, "TrajectoryProblem.path_points_per_segment", lower=0,
            upper=MAX_PATH_POINTS))
        if isinstance(self.path_constraints, PathConstraint | str):
            raise ParameterTypeError("TrajectoryProblem.path_constraints must be a tuple of "
                                     "PathConstraint objects, e.g. (circular_obstacle(...),)")
        set_(self, "path_constraints", tuple(self.path_constraints))
        for c in self.path_constraints:
            if not isinstance(c, PathConstraint):
                raise ParameterError(f"TrajectoryProblem.path_constraints must hold "
                                     f"PathConstraint objects, got {type(c).__name__}")

    @staticmethod
    def _box(value: Box | None, default: Box | None, size: int, name: str) -> Box:
        box = value if value is not None else (default if default is not None else _unbounded(size))
        if box.dim != size:
            raise DimensionError(f"TrajectoryProblem.{name} has dimension {box.dim}, need {size}")
        return box

    def _set_endpoints(self, n: int) -> None:
        for point, box, what in ((self.initial_state, self.initial_box, "initial"),
                                 (self.goal_state, self.goal_box, "goal")):
            if (point is None) == (box is None):
                raise ParameterError(
                    f"TrajectoryProblem: give exactly one of {what}_state and {what}_box")
            if box is not None and box.dim != n:
                raise DimensionError(f"TrajectoryProblem.{what}_box has dimension {box.dim}, "
                                     f"the plant has n = {n} states")
        if self.initial_state is not None:
            object.__setattr__(self, "initial_state",
                               _vector(self.initial_state, n, "initial_state"))
        if self.goal_state is not None:
            object.__setattr__(self, "goal_state", _vector(self.goal_state, n, "goal_state"))
        for what, point in (("initial_state", self.initial_state),
                            ("goal_state", self.goal_state)):
            if point is not None and not self.state_box.contains(point):
                raise ParameterError(
                    f"TrajectoryProblem.{what} {point.tolist()} lies outside the state bounds "
                    f"{self.state_box}; widen state_box or move the {what}")
        for what, box in (("initial_box", self.initial_box), ("goal_box", self.goal_box)):
            if box is not None and not (np.all(box.upper >= self.state_box.lower)
                                        and np.all(box.lower <= self.state_box.upper)):
                raise ParameterError(f"TrajectoryProblem.{what} {box} does not meet the state "
                                     f"bounds {self.state_box}")

    def _set_time(self) -> None:
        bounds = self.final_time_bounds
        if isinstance(bounds, str) or np.ndim(bounds) != 1 or len(bounds) != 2:
            raise ParameterTypeError(f"TrajectoryProblem.final_time_bounds must be a pair "
                                     f"(lower, upper), got {bounds!r}")
        lo = real(bounds[0], "TrajectoryProblem.final_time_bounds[0]")
        hi = real(bounds[1], "TrajectoryProblem.final_time_bounds[1]")
        if lo > hi:
            raise ParameterError(f"TrajectoryProblem.final_time_bounds = {(lo, hi)} are inverted "
                                 f"(lower > upper); swap them")
        if not lo > 0:
            raise ParameterError(f"TrajectoryProblem.final_time_bounds lower must be > 0, got {lo}")
        object.__setattr__(self, "final_time_bounds", (lo, hi))
        if self.final_time is not None:
            object.__setattr__(self, "final_time", positive_real(
                self.final_time, "TrajectoryProblem.final_time"))
        object.__setattr__(self, "time_weight", nonnegative_real(
            self.time_weight, "TrajectoryProblem.time_weight"))
        guess = self.final_time_guess
        if guess is not None:
            guess = real(guess, "TrajectoryProblem.final_time_guess")
            object.__setattr__(self, "final_time_guess", guess)
        if guess is not None and not (self.t_f_lower <= guess <= self.t_f_upper):
            raise ParameterError(f"TrajectoryProblem.final_time_guess = {guess} lies outside "
                                 f"[{self.t_f_lower}, {self.t_f_upper}]")

    # -- derived quantities ------------------------------------------------------

    @property
    def n(self) -> int:
        return self.plant.n

    @property
    def m(self) -> int:
        return self.plant.m

    @property
    def free_final_time(self) -> bool:
        return self.final_time is None

    @property
    def t_f_lower(self) -> float:
        return self.final_time if self.final_time is not None else self.final_time_bounds[0]

    @property
    def t_f_upper(self) -> float:
        return self.final_time if self.final_time is not None else self.final_time_bounds[1]

    @property
    def t_f_guess(self) -> float:
        if self.final_time_guess is not None:
            return float(self.final_time_guess)
        return 0.5 * (self.t_f_lower + self.t_f_upper)

    @property
    def start_point(self) -> np.ndarray:
        """x_0, or the centre of the initial box."""
        return self.initial_state if self.initial_state is not None else self.initial_box.center

    @property
    def goal_point(self) -> np.ndarray:
        """x_g, or the centre of the goal box (the nominal of Q and Q_f)."""
        return self.goal_state if self.goal_state is not None else self.goal_box.center

    @property
    def initial_set(self) -> Box:
        return self.initial_box if self.initial_box is not None else Box(*(self.initial_state,) * 2)

    @property
    def goal_set(self) -> Box:
        return self.goal_box if self.goal_box is not None else Box(*(self.goal_state,) * 2)

    @property
    def has_state_cost(self) -> bool:
        return bool(np.any(self.state_weight != 0))

    def running_cost(self, x, u):
        """l(x, u) = u'Ru + (x - x_g)'Q(x - x_g), in the scalar type of x and u."""
        u = np.asarray(u)
        cost = u @ self.input_weight @ u
        if self.has_state_cost:
            e = np.asarray(x) - self.goal_point
            cost = cost + e @ self.state_weight @ e
        return cost

    def final_cost(self, x):
        """(x - x_g)'Q_f(x - x_g), in the scalar type of x (0.0 when Q_f = 0)."""
        if not np.any(self.final_state_weight != 0):
            return 0.0
        e = np.asarray(x) - self.goal_point
        return e @ self.final_state_weight @ e

    @property
    def path_margins(self) -> np.ndarray:
        """The margin of every path-constraint component, stacked like :meth:`path_values`."""
        return np.array([c.margin for c in self.path_constraints for _ in range(c.size)])

    def path_values(self, x, u) -> np.ndarray:
        """All path-constraint components h(x, u) stacked (empty when there are none)."""
        if not self.path_constraints:
            return np.zeros(0)
        return np.concatenate([c.evaluate(x, u) for c in self.path_constraints])

    def with_segments(self, num_segments: int) -> TrajectoryProblem:
        """The same problem on ``num_segments`` segments."""
        return dataclasses.replace(self, num_segments=num_segments)
