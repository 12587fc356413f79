"""The comparison's cases: plant, reference, tube, goal, |w|, and the controllers of each.

A case is one of ``studies.bench.abcd``'s disturbed tube cases (the paper's
pendulum and unicycle tubes, |w| <= W), ``<case>_connected``: the same
tube rebuilt at the node spacing the synthesis diagnostics propose when its
node boxes leave gaps (``diagnostics_rules.connecting_node_spacing``), or
``cart_pole_w``: the beyond study's 4-D cart-pole problem (``cart_pole.sdf``,
its fixed-t_f multiple-shooting swing-up, the tube over the swing-up's end,
|w| <= (0, 0, 0.2, 0.2) on the accelerations; ``systems.abcd.catalog.
cart_pole_tube_setup``). Every
controller of a case sees the same plant, reference, tube, goal, initial
states and disturbances.

Controllers: the trackers of ``studies.compare.lqr`` (the case's own weights
and Bryson's rule) and the abstraction variants below:

- ``abcd``: the reach controller of the abstraction (sampled guarantee);
- ``abcd_inter``: the same with ``inter_sample=True`` (guarantee between samples);
- ``abcd_inter_fine`` (the full cart-pole only): ``abcd_inter`` on the input grid
  its synthesis diagnostics propose (the binding parameter: inputs every 5 N
  instead of 10 N; the finer grid holds every input of the coarser one).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from diagrams.abcd_loop import CellRegion
from studies.compare.judge import TubeJudge
from studies.compare.lqr import UNICYCLE_EXTENSION, LqrVariant, lqr_variants
from systems.abcd import UniformGrid
from systems.abcd.catalog import (
    QUICK_UNICYCLE_LENGTH,
    QUICK_UNICYCLE_TIME,
    UNICYCLE_LENGTH,
    UNICYCLE_TIME,
    CaseSetup,
    cart_pole_tube_setup,
    setup_case,
    unicycle_reference,
)
from systems.abcd.diagnostics.measures import tube_connectivity
from systems.abcd.diagnostics.rules import connecting_node_spacing
from systems.abcd.diagnostics.tuning import tube_options_of
from systems.abcd.tube import build_tube
from systems.errors import ParameterError

CONNECTED_SUFFIX = "_connected"
CART_POLE = "cart_pole_w"
CASE_NAMES = {True: ("pendulum_w", "unicycle_w", CART_POLE),
              False: ("pendulum_w", "pendulum_w" + CONNECTED_SUFFIX, "unicycle_w", CART_POLE)}
"""Cases run (quick, full)."""

SOLVED_REFERENCE_CASES = (CART_POLE,)
"""Cases whose reference is solved (seconds, not a stored table): the study solves it once
and hands it to every design process (``comparison_case(..., reference=...)``)."""


@dataclass(frozen=True)
class AbcdVariant:
    """A named abstraction design of a case.

    Attributes
    ----------
    name : str
    inter_sample : bool
        ``AbstractionOptions.inter_sample``: the domain holds between samples too.
    input_step : tuple of float, optional
        Input cell widths (one per input); None keeps the case's input grid.
    follows : str
        The variant whose synthesis diagnostics proposed ``input_step`` ("" if none).
    """

    name: str
    inter_sample: bool
    input_step: tuple[float, ...] | None = None
    follows: str = ""


ABCD_VARIANTS = ("abcd", "abcd_inter")
"""The abstraction variants of every case (sampled guarantee, guarantee between samples)."""

CART_POLE_FINE_INPUT_STEP = {False: 5.0}
"""abcd_inter_fine's input step in N (full run only: at quick sizes the proposed 8 N still
loses x_ref(t0), and quick mode stays small)."""

REFERENCE_POINTS_PER_TAU = 10
"""Dense samples of x_ref per sampling time for the judge's tracking error."""

@dataclass(frozen=True, eq=False)
class ComparisonCase:
    """One tube case as every controller of the comparison sees it.

    Attributes
    ----------
    name : str
    setup : CaseSetup
        The ABCD catalog's case (plant, tube, grid, options, reference).
    t_start : float
        Reference time of the tube's first node (s = 0 of every run).
    window : float
        Reference time the tube covers.
    lqr_reference : Reference
        What the trackers track (the unicycle's extended line).
    lqr_variants : tuple of LqrVariant
    abcd_variants : tuple of AbcdVariant
    """

    name: str
    setup: CaseSetup
    t_start: float
    window: float
    lqr_reference: object
    lqr_variants: tuple[LqrVariant, ...]
    abcd_variants: tuple[AbcdVariant, ...] = (AbcdVariant("abcd", False),
                                              AbcdVariant("abcd_inter", True))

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
        return tuple(v.name for v in self.lqr_variants) + tuple(v.name for v in
                                                                 self.abcd_variants)

    def abcd_variant(self, name: str) -> AbcdVariant | None:
        """The abstraction variant ``name``, or None (an LQR variant or unknown)."""
        return next((v for v in self.abcd_variants if v.name == name), None)

    def abcd_setup(self, name: str) -> CaseSetup:
        """The case's setup with variant ``name``'s ``inter_sample`` and input grid."""

        variant = self.abcd_variant(name)
        if variant is None:
            raise ParameterError(f"abcd_setup: variant must be one of "
                                 f"{[v.name for v in self.abcd_variants]}, got {name!r}")
        options = self.setup.options
        options = dataclasses.replace(options, abstraction=dataclasses.replace(
            options.abstraction, inter_sample=variant.inter_sample))
        setup = dataclasses.replace(self.setup, options=options)
        if variant.input_step is None:
            return setup
        grid = UniformGrid.from_box(self.plant.input_box, list(variant.input_step))
        return dataclasses.replace(setup, input_grid=grid, note=setup.note + (
            f"; here input step {', '.join(f'{e:g}' for e in variant.input_step)} instead (as "
            f"{variant.follows}'s diagnostics propose)"))

    def window_reference(self):
        """The reference on run time s = t - t_start (s in [-t_start, window])."""
        reference = self.setup.reference
        return dataclasses.replace(reference, times=reference.times - self.t_start)

    def judge(self) -> TubeJudge:
        """The comparison's judge of this case's runs."""

        tube = self.tube
        count = int(np.ceil(self.window / self.tau)) * REFERENCE_POINTS_PER_TAU + 1
        s = np.linspace(0.0, self.window, count)
        states = self.setup.reference.x(s + self.t_start).T
        return TubeJudge(
            tau=self.tau, domain=CellRegion(tube.grid, tube.domain),
            goal=CellRegion(tube.grid, tube.goal), reference_times=s, reference_states=states,
            delta=tube.delta, goal_center=tube.goal_box.center,
            goal_half_width=0.5 * tube.goal_box.width, window=self.window)


def comparison_case(name: str, quick: bool, reference=None) -> ComparisonCase:
    """The case ``name`` (``CASE_NAMES``) at quick or full size.

    ``reference``: for a case of ``SOLVED_REFERENCE_CASES``, its reference as
    solved before (it must belong to the case's plant); None solves it here.
    """
    if name not in CASE_NAMES[False]:
        raise ParameterError(f"comparison_case: unknown case {name!r}; cases are "
                             f"{CASE_NAMES[False]}")
    if reference is not None and name not in SOLVED_REFERENCE_CASES:
        raise ParameterError(f"comparison_case: case {name!r} builds its own reference; pass "
                             f"reference=None (only {SOLVED_REFERENCE_CASES} take one)")
    base = name.removesuffix(CONNECTED_SUFFIX)
    setup = (cart_pole_tube_setup(quick, reference, CART_POLE) if base == CART_POLE
             else setup_case(base, quick))
    if name != base:
        setup = connected_setup(setup)
    tube = setup.tube
    t_start, window = float(tube.node_times[0]), float(tube.node_times[-1] - tube.node_times[0])
    variants = lqr_variants(setup, base)
    lqr_reference = setup.reference
    abcd = (AbcdVariant("abcd", False), AbcdVariant("abcd_inter", True))
    if base == CART_POLE and quick in CART_POLE_FINE_INPUT_STEP:
        abcd += (AbcdVariant("abcd_inter_fine", True, (CART_POLE_FINE_INPUT_STEP[quick],),
                             follows="abcd_inter"),)
    if base == "unicycle_w":
        length, duration = ((QUICK_UNICYCLE_LENGTH, QUICK_UNICYCLE_TIME) if quick
                            else (UNICYCLE_LENGTH, UNICYCLE_TIME))
        lqr_reference = unicycle_reference(length * (1 + UNICYCLE_EXTENSION),
                                           duration * (1 + UNICYCLE_EXTENSION))
    return ComparisonCase(name, setup, t_start, window, lqr_reference, variants, abcd)


def connected_setup(setup: CaseSetup) -> CaseSetup:
    """``setup`` with its tube rebuilt at the node spacing that closes its gaps (if any)."""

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
