"""The comparison's cases and the designs of each: the two-stage LQR trackers and the abstractions.

A case is one of ``studies.bench_abcd``'s disturbed tube cases (the paper's
pendulum and unicycle tubes, |w| <= W) or ``<case>_connected``: the same
tube rebuilt at the node spacing the synthesis diagnostics propose when its
node boxes leave gaps (``diagnostics_rules.connecting_node_spacing``). Every
controller of a case sees the same plant, reference, tube, goal, initial
states and disturbances.

Controllers:

- ``lqr_paper`` (the pendulum only): the two-stage tracker with the paper's
  chapter-3 weights Q = diag(10, 1), R = 20;
- ``lqr_bryson``: Bryson's rule for the tube, Q = diag(1 / delta_i^2),
  R = diag(1 / u_max,j^2): a state error of one tube half-width costs what the
  full input costs;
- ``abcd``: the reach controller of the abstraction (sampled guarantee);
- ``abcd_inter``: the same with ``inter_sample=True`` (guarantee between samples).

Both trackers are saturated at the plant's input box and shifted in time by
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

from studies.bench_abcd import (
    QUICK_UNICYCLE_LENGTH,
    QUICK_UNICYCLE_TIME,
    UNICYCLE_LENGTH,
    UNICYCLE_TIME,
    CaseSetup,
    setup_case,
    unicycle_reference,
)
from studies.compare_judge import TubeJudge
from systems.errors import NotAnEquilibriumError, ParameterError, SolverFailedError

CONNECTED_SUFFIX = "_connected"
CASE_NAMES = {True: ("pendulum_w", "unicycle_w"),
              False: ("pendulum_w", "pendulum_w" + CONNECTED_SUFFIX, "unicycle_w")}
"""Cases run (quick, full)."""

ABCD_VARIANTS = ("abcd", "abcd_inter")

UNICYCLE_EXTENSION = 0.5
"""The unicycle tracker's reference runs this fraction of the tube's length past its end."""

REFERENCE_POINTS_PER_TAU = 10
"""Dense samples of x_ref per sampling time for the judge's tracking error."""

PAPER_WEIGHTS = (np.diag([10.0, 1.0]), np.array([[20.0]]))
"""Q, R of the paper's pendulum experiments (chapter 3)."""


@dataclass(frozen=True)
class LqrVariant:
    """A named choice of weights for the two-stage tracker."""

    name: str
    Q: np.ndarray
    R: np.ndarray
    note: str


@dataclass(frozen=True, eq=False)
class ComparisonCase:
    """One tube case as every controller of the comparison sees it.

    Attributes
    ----------
    name : str
    setup : CaseSetup
        bench_abcd's case (plant, tube, grid, options, reference).
    t_start : float
        Reference time of the tube's first node (s = 0 of every run).
    window : float
        Reference time the tube covers.
    lqr_reference : Reference
        What the trackers track (the unicycle's extended line).
    lqr_variants : tuple of LqrVariant
    """

    name: str
    setup: CaseSetup
    t_start: float
    window: float
    lqr_reference: object
    lqr_variants: tuple[LqrVariant, ...]

    @property
    def plant(self):
        return self.setup.plant

    @property
    def tube(self):
        return self.setup.tube

    @property
    def tau(self) -> float:
        return float(self.setup.options.abstraction.tau)

    @property
    def disturbance_bound(self) -> np.ndarray:
        return np.asarray(self.setup.options.disturbance_bound, dtype=float)

    @property
    def controllers(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.lqr_variants) + ABCD_VARIANTS

    def abcd_setup(self, variant: str) -> CaseSetup:
        """The case's setup, with ``inter_sample=True`` for ``abcd_inter``."""
        if variant not in ABCD_VARIANTS:
            raise ParameterError(f"abcd_setup: variant must be one of {ABCD_VARIANTS}, got "
                                 f"{variant!r}")
        if variant == "abcd":
            return self.setup
        options = self.setup.options
        inter = dataclasses.replace(options, abstraction=dataclasses.replace(
            options.abstraction, inter_sample=True))
        return dataclasses.replace(self.setup, options=inter)

    def window_reference(self):
        """The reference on run time s = t - t_start (s in [-t_start, window])."""
        reference = self.setup.reference
        return dataclasses.replace(reference, times=reference.times - self.t_start)

    def judge(self) -> TubeJudge:
        """The comparison's judge of this case's runs."""
        from diagrams.abcd_loop import CellRegion

        tube = self.tube
        count = int(np.ceil(self.window / self.tau)) * REFERENCE_POINTS_PER_TAU + 1
        s = np.linspace(0.0, self.window, count)
        states = self.setup.reference.x(s + self.t_start).T
        return TubeJudge(
            tau=self.tau, domain=CellRegion(tube.grid, tube.domain),
            goal=CellRegion(tube.grid, tube.goal), reference_times=s, reference_states=states,
            delta=tube.delta, goal_center=tube.goal_box.center,
            goal_half_width=0.5 * tube.goal_box.width, window=self.window)


def comparison_case(name: str, quick: bool) -> ComparisonCase:
    """The case ``name`` (``CASE_NAMES``) at quick or full size."""
    base = name.removesuffix(CONNECTED_SUFFIX)
    if base not in ("pendulum_w", "unicycle_w") or (name != base and base != "pendulum_w"):
        raise ParameterError(f"comparison_case: unknown case {name!r}; cases are "
                             f"{CASE_NAMES[False]}")
    setup = setup_case(base, quick)
    if name != base:
        setup = connected_setup(setup)
    tube = setup.tube
    t_start, window = float(tube.node_times[0]), float(tube.node_times[-1] - tube.node_times[0])
    variants = lqr_variants(setup)
    if base == "unicycle_w":
        length, duration = ((QUICK_UNICYCLE_LENGTH, QUICK_UNICYCLE_TIME) if quick
                            else (UNICYCLE_LENGTH, UNICYCLE_TIME))
        lqr_reference = unicycle_reference(length * (1 + UNICYCLE_EXTENSION),
                                           duration * (1 + UNICYCLE_EXTENSION))
        variants = tuple(v for v in variants if v.name != "lqr_paper")
    else:
        lqr_reference = setup.reference
    return ComparisonCase(name, setup, t_start, window, lqr_reference, variants)


def connected_setup(setup: CaseSetup) -> CaseSetup:
    """``setup`` with its tube rebuilt at the node spacing that closes its gaps (if any)."""
    from systems.abcd.diagnostics_measures import tube_connectivity
    from systems.abcd.diagnostics_rules import connecting_node_spacing
    from systems.abcd.tube import build_tube
    from systems.abcd.tuning import tube_options_of

    tau = float(setup.options.abstraction.tau)
    connectivity = tube_connectivity(setup.tube, tau)
    if connectivity.connected:
        return dataclasses.replace(setup, name=setup.name + CONNECTED_SUFFIX)
    spacing = connecting_node_spacing(connectivity, tau)
    options = dataclasses.replace(tube_options_of(setup.tube), node_spacing=spacing)
    tube = build_tube(setup.reference, options, setup.tube.state_box)
    return dataclasses.replace(
        setup, name=setup.name + CONNECTED_SUFFIX, grid=tube.grid, domain=tube.domain,
        target=tube.goal, tube=tube, initial_state=tube.node_states[0],
        note=setup.note + f"; node spacing {spacing:g} s (closes the tube's gaps)")


def lqr_variants(setup: CaseSetup) -> tuple[LqrVariant, ...]:
    delta = setup.tube.delta
    u_max = np.maximum(np.abs(setup.plant.input_box.lower), np.abs(setup.plant.input_box.upper))
    bryson = LqrVariant("lqr_bryson", np.diag(1.0 / delta**2), np.diag(1.0 / u_max**2),
                        "Bryson's rule: Q = diag(1/delta^2), R = diag(1/u_max^2)")
    paper = LqrVariant("lqr_paper", PAPER_WEIGHTS[0], PAPER_WEIGHTS[1],
                       "the paper's chapter-3 weights Q = diag(10, 1), R = 20")
    return (paper, bryson)


@dataclass(frozen=True, eq=False)
class LqrDesign:
    """A tracker on run time (shifted by -t_start), its design time and how it was made."""

    tracker: object
    design_s: float
    note: str


def design_lqr(case: ComparisonCase, variant: LqrVariant) -> LqrDesign:
    """The two-stage tracker of ``variant`` on the case, or the stated replacement."""
    from systems.lqr import TwoStageTrackerOptions, design_two_stage_tracker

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
    from systems.lqr import TwoStageTrackerOptions, design_two_stage_tracker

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
    from pydrake.systems.controllers import LinearQuadraticRegulator

    from systems.lqr.stage2 import design_stage2
    from systems.lqr.tracker import TwoStageTracker
    from systems.weights import validated_weights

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
