"""The two-stage LQR tracker: design, the design's saveable result, and its Drake System.

The law (paper eq. 3.3.6 and 3.3.12, with Drake's affine term k0, see stage2):

.. math::

    u(t) = \\begin{cases}
        u_{ref}(t) - K(t) (x - x_{ref}(t)) - k_0(t), & t < t_f \\\\
        u_f - K_\\infty (x - x_f), & t \\ge t_f
    \\end{cases}

optionally saturated to the plant's input box. K(t_f) = R^{-1} B^T(t_f)
S_stage1 equals K_inf when the reference ends at (x_f, u_f), so the gain is
continuous at t_f. The System is C++ only: one stateless
TrajectoryAffineSystem u = -K(t) x + y0(t) with the feedforward
y0 = u_ref + K x_ref - k0 formed exactly as a piecewise polynomial (products
of the cubic pieces on the union of breaks), and an optional Saturation.
Every trajectory gets a constant segment after t_f, so the law is exact for
all t >= t_f (a PiecewisePolynomial would otherwise extrapolate its last
cubic). One affine system rather than a composition of TrajectorySources,
Adders and a gain-only TrajectoryAffineSystem: fewer systems to evaluate per
step of a closed-loop simulation.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Adder, Saturation, TrajectoryAffineSystem, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from systems.errors import DimensionError, NotAnEquilibriumError, ParameterTypeError
from systems.fileformat import check_identity
from systems.lqr.piecewise import affine_combination, held_after, scaled
from systems.lqr.stage1 import design_stage1
from systems.lqr.stage2 import check_reference_matches, design_stage2
from systems.lqr.tracker_file import (
    ARRAYS,
    SCALARS,
    TEXTS,
    TRAJECTORIES,
    read_tracker_fields,
    write_tracker_fields,
)
from systems.plants.arguments import parameters_from_mapping
from systems.plants.plant import EQUILIBRIUM_TOLERANCE, Plant
from systems.trajopt.reference import Reference
from systems.trajopt.reference_gate import check_quality, check_reference_quality, reference_reason
from systems.validation import finite_array, instance_of, positive_real

_log = logging.getLogger(__name__)

TERMINAL_GAP_WARNING = 1e-6
"""|x_ref(t_f) - x_f| above this is logged: the law then jumps at t_f."""


@dataclass(frozen=True, eq=False)
class TwoStageTrackerOptions:
    """Options of :func:`design_two_stage_tracker`.

    Attributes
    ----------
    Q, R : array_like
        Weights of both stages (eq. 3.3.4, 3.3.9); Q = Q^T >= 0, R = R^T > 0.
    saturate : bool
        Clip u to the plant's input box in the tracker System (default True:
        the plant cannot apply more). With False the law is the paper's,
        unsaturated; a Monte-Carlo result then reports how often and by how
        much u left the box (``MonteCarloResult.input_bound_summary()``).
    goal_state, goal_input : array_like, optional
        (x_f, u_f). Default: the reference's goal (or its last knot) and
        u_ref(t_f). Must be an equilibrium.
    equilibrium_tolerance : float
        Largest |f(x_f, u_f)|_inf accepted.
    use_square_root_method : bool
        Drake's square-root Riccati integration in stage 2.
    """

    Q: np.ndarray
    R: np.ndarray
    saturate: bool = True
    goal_state: np.ndarray | None = None
    goal_input: np.ndarray | None = None
    equilibrium_tolerance: float = EQUILIBRIUM_TOLERANCE
    use_square_root_method: bool = False

    def __post_init__(self):
        set_ = object.__setattr__
        # Shapes and definiteness are checked against the plant by systems.weights.
        set_(self, "Q", _numbers(self.Q, "TwoStageTrackerOptions.Q"))
        set_(self, "R", _numbers(self.R, "TwoStageTrackerOptions.R"))
        for name in ("goal_state", "goal_input"):
            value = getattr(self, name)
            if value is not None:
                set_(self, name, _numbers(value, f"TwoStageTrackerOptions.{name}", (None,)))
        for name in ("saturate", "use_square_root_method"):
            set_(self, name, bool(instance_of(getattr(self, name),
                                              f"TwoStageTrackerOptions.{name}", (bool, np.bool_))))
        set_(self, "equilibrium_tolerance", positive_real(
            self.equilibrium_tolerance, "TwoStageTrackerOptions.equilibrium_tolerance"))

    @classmethod
    def from_mapping(cls, values: Mapping[str, object]) -> TwoStageTrackerOptions:
        """Build from a mapping; unknown names raise ParameterError listing the valid ones."""
        return parameters_from_mapping(cls, values)


@dataclass(frozen=True, eq=False)
class TwoStageTracker:
    """The two-stage design as plain data, and the Drake System it defines.

    Attributes
    ----------
    Q, R, Qf : ndarray
        Weights; Qf = S_stage1 (eq. 3.3.11).
    x_f, u_f : ndarray
        Goal equilibrium.
    K_stage1, S_stage1 : ndarray
        Stage-1 gain and Riccati solution (eq. 3.3.6, 3.2.32).
    K, S, k0 : PiecewisePolynomial
        Stage-2 K(t), S(t), k0(t) on [t0, t_f] (eq. 3.3.12, 3.2.27).
    x_ref, u_ref : PiecewisePolynomial
        The reference the design tracks.
    t0, t_f : float
    input_lower, input_upper : ndarray
        The plant's input box, used when ``saturate``.
    saturate : bool
    stage2_solve_s : float
        Wall time of the stage-2 Riccati solve.
    plant_identity : dict
        ``Plant.identity()`` of the plant it was designed for (empty for a
        tracker assembled by hand); closed loops refuse another plant.
    reference_quality, reference_reason : str
        The quality of the reference it was designed along and why
        (systems/trajopt/reference_gate.py; "" when not assessed): the designs
        built on the tracker (MPC, funnel, LQG) check it again.
    """

    Q: np.ndarray
    R: np.ndarray
    Qf: np.ndarray
    x_f: np.ndarray
    u_f: np.ndarray
    K_stage1: np.ndarray
    S_stage1: np.ndarray
    K: PiecewisePolynomial
    S: PiecewisePolynomial
    k0: PiecewisePolynomial
    x_ref: PiecewisePolynomial
    u_ref: PiecewisePolynomial
    t0: float
    t_f: float
    input_lower: np.ndarray
    input_upper: np.ndarray
    saturate: bool = True
    stage2_solve_s: float = float("nan")
    plant_identity: dict = field(default_factory=dict)
    reference_quality: str = ""
    reference_reason: str = ""

    @property
    def num_states(self) -> int:
        return int(self.x_f.size)

    @property
    def num_inputs(self) -> int:
        return int(self.u_f.size)

    def gain(self, t: float) -> np.ndarray:
        """K(t) for t < t_f, K_stage1 from t_f on."""
        return self.K.value(t) if t < self.t_f else self.K_stage1.copy()

    def control(self, t: float, x) -> np.ndarray:
        """The law at one (t, x), evaluated in Python (for checks; the System is the fast path)."""
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.size != self.num_states:
            raise DimensionError(f"x must have {self.num_states} components, got {x.size}")
        if t < self.t_f:
            u = (self.u_ref.value(t).reshape(-1) - self.K.value(t) @ (x - self.x_ref.value(t)
                 .reshape(-1)) - self.k0.value(t).reshape(-1))
        else:
            u = self.u_f - self.K_stage1 @ (x - self.x_f)
        return np.clip(u, self.input_lower, self.input_upper) if self.saturate else u

    @property
    def terminal_gap(self) -> float:
        """|x_ref(t_f) - x_f|_2: zero when the reference ends exactly at the goal."""
        return float(np.linalg.norm(self.x_ref.value(self.t_f).reshape(-1) - self.x_f))

    def check_plant(self, plant: Plant, allow_identity_mismatch: bool = False) -> None:
        """Refuse to drive ``plant`` unless it is the plant this tracker was designed for.

        Raises
        ------
        DimensionError
            If n or m differ.
        IdentityMismatchError
            If the recorded identity differs (e.g. a pendulum tracker on a
            pendulum of mass 2), unless ``allow_identity_mismatch``.
        """
        instance_of(plant, "plant", Plant)
        if self.num_states != plant.n or self.num_inputs != plant.m:
            raise DimensionError(
                f"tracker has n = {self.num_states}, m = {self.num_inputs}; {plant.name} has "
                f"n = {plant.n}, m = {plant.m}: design the tracker for this plant")
        check_identity(plant.identity(), self.plant_identity, "the two-stage tracker",
                       allow_identity_mismatch)

    def check_reference(self, where: str, allow_failed_reference: bool = False) -> None:
        """The reference gate (systems/trajopt/reference_gate.py) on the quality this tracker
        records of its reference: a design built on the tracker calls it first."""
        check_quality(self.reference_quality, self.reference_reason, where,
                      allow_failed_reference)

    def with_saturation(self, saturate: bool) -> TwoStageTracker:
        """The same design with saturation switched on or off."""
        return dataclasses.replace(self, saturate=bool(saturate))

    def controller_system(self) -> Diagram:
        """The tracker as a Drake Diagram: input "x" (n), outputs "u" (m) and "tracking_error".

        "tracking_error" is x - x_ref(t) (x - x_f from t_f on); "u" is saturated
        when ``saturate``.
        """
        n, m = self.num_states, self.num_inputs
        x_ref = held_after(self.x_ref, self.x_f)
        K = held_after(self.K, self.K_stage1)
        builder = DiagramBuilder()
        law = builder.AddSystem(_stateless_affine(
            D=scaled(K, -1.0),
            y0=affine_combination(
                [held_after(self.u_ref, self.u_f), scaled(held_after(self.k0, np.zeros(m)), -1.0)],
                [(K, x_ref)]),
        ))
        law.set_name("law")
        output = law.get_output_port(0)
        if self.saturate:
            saturation = builder.AddSystem(Saturation(self.input_lower, self.input_upper))
            saturation.set_name("saturation")
            builder.Connect(output, saturation.get_input_port(0))
            output = saturation.get_output_port(0)
        # The error path is evaluated only when something (a logger) reads it.
        minus_x_ref = builder.AddSystem(TrajectorySource(scaled(x_ref, -1.0)))
        minus_x_ref.set_name("minus_x_ref")
        error = builder.AddSystem(Adder(2, n))
        error.set_name("tracking_error")
        builder.Connect(minus_x_ref.get_output_port(0), error.get_input_port(1))
        builder.ExportInput(law.get_input_port(0), "x")
        builder.ConnectInput("x", error.get_input_port(0))
        builder.ExportOutput(output, "u")
        builder.ExportOutput(error.get_output_port(0), "tracking_error")
        diagram = builder.Build()
        diagram.set_name("two_stage_lqr_tracker")
        return diagram

    # -- persistence --------------------------------------------------------------

    def save(self, path: str | Path) -> Path:
        """Write to ``.npz`` (systems/fileformat.py: kind "two_stage_tracker", the plant's
        identity; arrays, each trajectory as breaks + coefficients, no pickle).

        Raises ParameterError when ``plant_identity`` is empty (a file without one would bind
        to any plant): set ``plant_identity=plant.identity()`` first."""
        fields = {name: getattr(self, name)
                  for name in (*ARRAYS, *SCALARS, *TRAJECTORIES, *TEXTS, "saturate")}
        return write_tracker_fields(path, fields, self.plant_identity)

    @classmethod
    def load(cls, path: str | Path) -> TwoStageTracker:
        """Read a file written by :meth:`save`, checking every field (FileFormatError)."""
        fields, identity = read_tracker_fields(path)
        return cls(**fields, plant_identity=identity)


def _numbers(value, name: str, shape=None) -> np.ndarray:
    """A finite float array; strings are refused even when numpy could parse them ("10")."""
    if isinstance(value, str | bytes) or np.asarray(value).dtype.kind in "USO":
        raise ParameterTypeError(f"{name} must be an array of real numbers, got {value!r} "
                                 f"({type(value).__name__})")
    return finite_array(value, name, shape)


def _stateless_affine(D: PiecewisePolynomial, y0: PiecewisePolynomial) -> TrajectoryAffineSystem:
    """y = D(t) u + y0(t) as a TrajectoryAffineSystem with no state."""
    rows, cols = D.rows(), D.cols()

    def empty(r: int, c: int) -> PiecewisePolynomial:
        return PiecewisePolynomial(np.zeros((r, c)))

    return TrajectoryAffineSystem(empty(0, 0), empty(0, cols), empty(0, 1), empty(rows, 0),
                                  D, y0, 0.0)


def design_two_stage_tracker(
    plant: Plant, reference: Reference, options: TwoStageTrackerOptions,
    allow_identity_mismatch: bool = False, allow_failed_reference: bool = False,
) -> TwoStageTracker:
    """Two-stage LQR design (paper Sec. 3.3): stage 1 at the goal, stage 2 along the reference.

    Parameters
    ----------
    plant : Plant
    reference : Reference
        Ends at (or very near) the goal equilibrium.
    options : TwoStageTrackerOptions
    allow_identity_mismatch : bool
        Design along a reference solved for other dynamics (a robustness study)
        with a logged warning instead of an error.
    allow_failed_reference : bool
        Design along a reference of quality "failed" (with a warning) instead of
        refusing it (systems/trajopt/reference_gate.py); "acceptable" always warns.

    Returns
    -------
    TwoStageTracker

    Raises
    ------
    FailedReferenceError
        The reference's quality is "failed" and ``allow_failed_reference`` is False.
    NotAnEquilibriumError
        If (x_f, u_f) is not an equilibrium of the plant.
    IdentityMismatchError
        If the reference was solved for other dynamics
        (:func:`systems.lqr.stage2.check_reference_matches`).
    DimensionError, MatrixConditionError, SolverFailedError
    """
    instance_of(plant, "design_two_stage_tracker plant", Plant)
    instance_of(reference, "design_two_stage_tracker reference", Reference)
    instance_of(options, "design_two_stage_tracker options", TwoStageTrackerOptions)
    instance_of(allow_identity_mismatch, "design_two_stage_tracker allow_identity_mismatch", bool)
    check_reference_quality(reference, "design_two_stage_tracker", allow_failed_reference)
    check_reference_matches(plant, reference, allow_identity_mismatch)
    x_f, u_f = _goal(plant, reference, options)
    stage1 = design_stage1(plant, x_f, u_f, options.Q, options.R, options.equilibrium_tolerance)
    stage2 = design_stage2(plant, reference, stage1.Q, stage1.R, stage1.S,
                           options.use_square_root_method, allow_identity_mismatch)
    tracker = TwoStageTracker(
        Q=stage1.Q, R=stage1.R, Qf=stage1.S.copy(), x_f=x_f, u_f=u_f,
        K_stage1=stage1.K, S_stage1=stage1.S, K=stage2.K, S=stage2.S, k0=stage2.k0,
        x_ref=reference.state_trajectory(), u_ref=reference.input_trajectory(),
        t0=reference.t0, t_f=reference.t_f,
        input_lower=np.array(plant.input_box.lower), input_upper=np.array(plant.input_box.upper),
        saturate=bool(options.saturate), stage2_solve_s=stage2.solve_s,
        plant_identity=plant.identity(), reference_quality=reference.quality,
        reference_reason=reference_reason(reference) if reference.quality else "",
    )
    if tracker.terminal_gap > TERMINAL_GAP_WARNING:
        _log.warning("reference ends %.3e from the goal; the law jumps at t_f",
                     tracker.terminal_gap)
    return tracker


def _goal(plant: Plant, reference: Reference, options: TwoStageTrackerOptions):
    if options.goal_state is not None:
        x_f = np.asarray(options.goal_state, dtype=float).reshape(-1)
    elif reference.goal.size == plant.n:
        x_f = reference.goal.copy()
    else:
        x_f = reference.x_final
    if options.goal_input is not None:
        u_f = np.asarray(options.goal_input, dtype=float).reshape(-1)
    else:
        u_f = reference.u_final
    if x_f.size != plant.n:
        raise DimensionError(f"goal_state must have {plant.n} components, got {x_f.size}")
    if u_f.size != plant.m:
        raise DimensionError(f"goal_input must have {plant.m} components, got {u_f.size}")
    try:
        plant.check_equilibrium(x_f, u_f, options.equilibrium_tolerance)
    except NotAnEquilibriumError as error:
        source = "goal_input" if options.goal_input is not None else "u_ref(t_f) (the default)"
        raise NotAnEquilibriumError(
            f"two-stage tracker: the goal (x_f, u_f) with u_f from {source} is not an "
            f"equilibrium: {error}. Pass TwoStageTrackerOptions(goal_input=u) with "
            f"f(x_f, u) = 0 (or another goal_state)",
            residual=error.residual,
        ) from error
    return x_f, u_f
