"""The comparison's two-stage LQR trackers: the weights of each case and how each is designed.

Controllers:

- ``lqr_paper`` (the pendulum only): the two-stage tracker with the paper's
  chapter-3 weights Q = diag(10, 1), R = 20;
- ``lqr_beyond`` (the cart-pole only): the beyond study's tracker weights
  Q = diag(10, 10, 1, 1), R = 0.01;
- ``lqr_bryson``: Bryson's rule for the tube, Q = diag(1 / delta_i^2),
  R = diag(1 / u_max,j^2): a state error of one tube half-width costs what the
  full input costs.

Every tracker is saturated at the plant's input box and shifted in time by
-t_start, so that s = 0 is the tube's first node for every controller.

Where no two-stage design exists the case says so: the unicycle's reference
ends moving, (x_f, u_f = (v, 0)) is no equilibrium, and at rest (u_f = 0)
its linearization A = 0, B of rank 2 < 3 is not stabilizable. Its tracker is
then stage 2 along the straight reference extended past the tube's end, with
S(t_f) the algebraic Riccati solution of the error dynamics along the line
(time-invariant: A and B are constant on a straight line at constant speed),
and the runs end before the extension does.
"""

from __future__ import annotations

import copy
import dataclasses
import time
from dataclasses import dataclass

import numpy as np
from pydrake.systems.controllers import LinearQuadraticRegulator

from systems.errors import NotAnEquilibriumError, SolverFailedError
from systems.lqr import TwoStageTrackerOptions, design_two_stage_tracker
from systems.lqr.stage2 import design_stage2
from systems.lqr.tracker import TwoStageTracker
from systems.trajopt.catalog import CART_POLE_SDF_TRACKER_WEIGHTS
from systems.weights import validated_weights

UNICYCLE_EXTENSION = 0.5
"""The unicycle tracker's reference runs this fraction of the tube's length past its end."""

PAPER_WEIGHTS = (np.diag([10.0, 1.0]), np.array([[20.0]]))
"""Q, R of the paper's pendulum experiments (chapter 3)."""


@dataclass(frozen=True)
class LqrVariant:
    """A named choice of weights for the two-stage tracker."""

    name: str
    Q: np.ndarray
    R: np.ndarray
    note: str


def lqr_variants(setup, base: str) -> tuple[LqrVariant, ...]:
    """The case's own weights (the paper's, the beyond study's; none for the unicycle), Bryson's."""
    delta = setup.tube.delta
    u_max = np.maximum(np.abs(setup.plant.input_box.lower), np.abs(setup.plant.input_box.upper))
    bryson = LqrVariant("lqr_bryson", np.diag(1.0 / delta**2), np.diag(1.0 / u_max**2),
                        "Bryson's rule: Q = diag(1/delta^2), R = diag(1/u_max^2)")
    if base == "pendulum_w":
        return (LqrVariant("lqr_paper", PAPER_WEIGHTS[0], PAPER_WEIGHTS[1],
                           "the paper's chapter-3 weights Q = diag(10, 1), R = 20"), bryson)
    if base == "cart_pole_w":
        Q, R = CART_POLE_SDF_TRACKER_WEIGHTS
        return (LqrVariant("lqr_beyond", Q, R, "the beyond study's cart-pole weights Q = diag("
                           f"{', '.join(f'{q:g}' for q in np.diag(Q))}), R = {R[0, 0]:g}"),
                bryson)
    return (bryson,)


@dataclass(frozen=True, eq=False)
class LqrDesign:
    """A tracker on run time (shifted by -t_start), its design time and how it was made."""

    tracker: object
    design_s: float
    note: str


def design_lqr(case, variant: LqrVariant) -> LqrDesign:
    """The two-stage tracker of ``variant`` on the case, or the stated replacement."""

    plant, reference = case.plant, case.lqr_reference
    start = time.perf_counter()
    try:
        tracker = design_two_stage_tracker(plant, reference,
                                           TwoStageTrackerOptions(Q=variant.Q, R=variant.R))
        note = f"two-stage LQR ({variant.note}), saturated at the input box"
    except (NotAnEquilibriumError, SolverFailedError) as moving:
        tracker = moving_goal_tracker(plant, reference, variant.Q, variant.R)
        note = (f"no two-stage design: {why_no_stage1(plant, reference, variant, moving)}. "
                f"Instead: stage 2 along the reference extended {UNICYCLE_EXTENSION:.0%} past "
                f"the tube, S(t_f) = the Riccati solution of the error dynamics along the line "
                f"({variant.note}), saturated")
    design_s = time.perf_counter() - start
    return LqrDesign(shifted_tracker(tracker, case.t_start), design_s, note)


def why_no_stage1(plant, reference, variant: LqrVariant, error: Exception) -> str:
    """Why stage 1 fails at the reference's end: with u_f = u_ref(t_f) and at rest (u_f = 0)."""

    x_f, u_f = reference.x_final, reference.u_final
    residual = float(np.max(np.abs(plant.f(x_f, u_f))))
    A, B = plant.jacobians(x_f, np.zeros(plant.m))
    n = plant.n
    controllability = np.hstack([np.linalg.matrix_power(A, k) @ B for k in range(n)])
    rank = int(np.linalg.matrix_rank(controllability))
    try:
        design_two_stage_tracker(plant, reference, TwoStageTrackerOptions(
            Q=variant.Q, R=variant.R, goal_input=np.zeros(plant.m)))
        at_rest = "a design exists"
    except (NotAnEquilibriumError, SolverFailedError) as rest:
        at_rest = f"{type(rest).__name__} (controllability rank {rank} < n = {n})"
    return (f"u_f = u_ref(t_f) = {np.round(u_f, 4).tolist()} is no equilibrium "
            f"(|f(x_f, u_f)|_inf = {residual:.3g}, {type(error).__name__}); at rest, u_f = 0: "
            f"{at_rest}")


def moving_goal_tracker(plant, reference, Q, R):
    """Stage 2 along a trim reference with S(t_f) from the Riccati equation of its error dynamics.

    Raises SolverFailedError unless (A, B) are the same at the reference's two
    ends (a trim trajectory: the error dynamics are time-invariant).
    """

    Q, R = validated_weights(Q, R, plant.n, plant.m)
    x_f, u_f = reference.x_final, reference.u_final
    A, B = plant.jacobians(x_f, u_f)
    A0, B0 = plant.jacobians(reference.states[:, 0], reference.inputs[:, 0])
    if not (np.allclose(A, A0, atol=1e-9) and np.allclose(B, B0, atol=1e-9)):
        raise SolverFailedError("moving_goal_tracker: the linearization differs along the "
                                "reference; it is not a trim trajectory", status="not_trim")
    K, S = LinearQuadraticRegulator(A, B, Q, R)
    S = 0.5 * (S + S.T)
    stage2 = design_stage2(plant, reference, Q, R, S)
    return TwoStageTracker(
        Q=Q, R=R, Qf=S.copy(), x_f=x_f, u_f=u_f, K_stage1=np.asarray(K), S_stage1=S, K=stage2.K,
        S=stage2.S, k0=stage2.k0, x_ref=reference.state_trajectory(),
        u_ref=reference.input_trajectory(), t0=reference.t0, t_f=reference.t_f,
        input_lower=np.array(plant.input_box.lower), input_upper=np.array(plant.input_box.upper),
        saturate=True, stage2_solve_s=stage2.solve_s, plant_identity=plant.identity())


def shifted_tracker(tracker, shift: float):
    """The same tracker on time t - shift (every trajectory moved left by ``shift``)."""
    def moved(trajectory):
        copied = copy.deepcopy(trajectory)
        copied.shiftRight(-float(shift))
        return copied

    return dataclasses.replace(
        tracker, K=moved(tracker.K), S=moved(tracker.S), k0=moved(tracker.k0),
        x_ref=moved(tracker.x_ref), u_ref=moved(tracker.u_ref), t0=tracker.t0 - shift,
        t_f=tracker.t_f - shift)
