r"""From measurements to advice: which parameter binds a reach synthesis, and a value to try.

The rules, in the order they are tried (the first binding one names the
parameter), each from a measurement of ``measures``:

1. ``radius_cells`` / ``domain``: the initial state lies outside the domain.
2. ``node_spacing``: consecutive tube node boxes do not overlap. It binds for an
   ``inter_sample`` abstraction (no pair may cross a gap); otherwise it is
   advice (the reference itself leaves the tube, nothing holds between samples).
   Proposed: the largest tau / k at most 0.9 times the spacing that closes the
   widest step.
3. ``tau`` up: the state barely moves per step. On a tube: the median advance
   along the reference per tau, a_i cells (``TubeConnectivity.motion_cells``),
   stays below (p_i - 1) / 2 + 1 in its largest dimension i (p_i the median
   post width in cells): a post then reaches back over its own cell along the
   tube. Without a tube: in no dimension does the median post clear its source
   cell (median displacement d_i <= (p_i - 1) / 2). Either way also when at
   least ``self_loop_fraction`` of the losing cells' usable posts hold their
   source cell (or that many losing cells are *stuck*: every usable post holds
   it). The advance is about linear in tau, so the proposed tau is
   tau ((p_i - 1)/2 + 1) / a_i (or / d_i), clipped to ``TAU_FACTOR_RANGE``;
   a finer eta (more cells per advance, more cells in all) is the alternative.
4. ``radius_cells`` up: a post spans at least half the tube's cross-section
   2 n_i + 1 in some dimension (inflation r'/(eta/2) and the disturbance's
   2 W tau / eta): p_i the larger of the median usable post and the narrowest
   post by its growth bound (``bound_cells``, known even when every post leaves
   the domain); proposed n_i = 2 p_i there, so a post spans a quarter.
5. ``tau`` down or ``inputs``: fewer than ``USABLE_FLOOR`` of the losing cells'
   pairs are usable (their posts leave the domain), and neither too-wide posts
   nor binding gaps explain it. If a step moves more cells
   than the tube's half-width, tau is too large (proposed tau / 2); else the
   input grid is too coarse (proposed half its spacing).
6. ``eta``: none of the above, yet the set is small or x0 loses: the posts of
   the losing cells meet losing cells; a finer eta tightens the rounding of a
   post to whole cells (proposed eta / 2 where posts span 2 or more cells).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from systems.abcd.abstraction import Abstraction
from systems.abcd.diagnostics.measures import (
    InitialStateReport,
    PostStatistics,
    TubeConnectivity,
)
from systems.abcd.tube import Tube

PARAMETERS = ("tau", "eta", "radius_cells", "node_spacing", "inputs", "domain")
"""The parameters a suggestion can name (``radius_cells`` is the tube width n_i)."""

TAU_FACTOR_RANGE = (2.0, 10.0)
"""A proposed larger tau is the current one times a factor clipped to this range."""

WIDE_POST = 0.5
"""A post spanning this fraction of the tube's cross-section (in cells) or more is too wide."""

USABLE_FLOOR = 0.25
"""Below this fraction of usable pairs (of the losing cells) posts mostly leave the domain."""

SPACING_MARGIN = 0.9
"""A proposed node spacing is at most this times the spacing that just closes the gaps."""


@dataclass(frozen=True)
class Suggestion:
    """Change ``parameter`` from ``current`` to ``proposed`` (one value per dimension or one).

    ``binding`` is False for advice that does not limit this synthesis.
    """

    parameter: str
    current: tuple[float, ...]
    proposed: tuple[float, ...]
    reason: str
    binding: bool = True

    def describe(self) -> str:
        kind = "change" if self.binding else "also consider"
        return (f"{kind} {self.parameter}: {_text(self.current)} -> {_text(self.proposed)}: "
                f"{self.reason}")


@dataclass(frozen=True)
class MeasuredEffect:
    """Abstraction + reach re-run with one suggested value (``systems.abcd.diagnostics.tuning``).

    ``skipped`` says why nothing was run (too large to be cheap, or a change
    the problem cannot express); then the counts are -1.
    """

    parameter: str
    value: tuple[float, ...]
    cells: int = -1
    winning: int = -1
    initial_wins: bool | None = None
    initial_value: int = -1
    seconds: float = float("nan")
    skipped: str = ""

    @property
    def winning_fraction(self) -> float:
        return self.winning / self.cells if self.cells > 0 else float("nan")

    def describe(self) -> str:
        if self.skipped:
            return f"{self.parameter} = {_text(self.value)}: not measured ({self.skipped})"
        wins = ""
        if self.initial_wins is not None:
            wins = (f", the initial state wins with V = {self.initial_value}" if self.initial_wins
                    else ", the initial state loses")
        return (f"{self.parameter} = {_text(self.value)}: {self.winning} of {self.cells} cells "
                f"win ({self.winning_fraction:.1%}){wins} [{self.seconds:.2f} s]")


def _text(values) -> str:
    return "(" + ", ".join(f"{v:.4g}" for v in values) + ")"


def suggestions_for(abstraction: Abstraction, posts: PostStatistics,
                    connectivity: TubeConnectivity | None, initial: InitialStateReport | None,
                    tube: Tube | None, small: bool,
                    self_loop_fraction: float) -> list[Suggestion]:
    """The suggestions of the module docstring's rules, binding ones first."""
    worried = small or (initial is not None and not initial.wins)
    eta, tau = abstraction.grid.eta, abstraction.tau
    radius = None if tube is None else np.rint(tube.delta / eta)
    found: list[Suggestion] = []
    if initial is not None and not initial.in_domain:
        found.append(_outside_domain(initial, tube, eta, radius))
    if connectivity is not None and not connectivity.connected:
        found.append(_gaps(connectivity, tau, worried and abstraction.inter_sample))
    if worried and posts.cells and (_barely_moving(posts, connectivity) or max(
            posts.self_loop_fraction, posts.stuck_fraction) >= self_loop_fraction):
        found += _tau_up(posts, connectivity, tau, eta)
    if worried and radius is not None:
        width = np.fmax(posts.post_cells, posts.bound_cells)
        wide = width >= WIDE_POST * (2 * radius + 1)
        if np.any(wide):
            found.append(_tube_too_narrow(posts, width, radius, wide))
    explained = any(s.parameter == "radius_cells" or (s.parameter == "node_spacing" and s.binding)
                    for s in found)  # too-wide posts or gaps already explain unusable pairs
    if worried and posts.cells and posts.usable_fraction < USABLE_FLOOR and not explained:
        found.append(_posts_leave(posts, abstraction, radius))
    if worried and not any(s.binding for s in found):
        found.append(_finer_eta(posts, eta))
    return sorted(found, key=lambda s: not s.binding)  # stable: binding ones first, in order


def _outside_domain(initial, tube, eta, radius) -> Suggestion:
    if tube is None:
        return Suggestion("domain", tuple(initial.state), tuple(initial.state),
                          "the initial state is outside the domain: enlarge the domain to hold "
                          "it")
    distance = np.ceil(np.abs(initial.state - tube.node_states[0]) / eta)
    proposed = np.maximum(radius, distance + 1)
    return Suggestion("radius_cells", tuple(radius), tuple(proposed),
                      "the initial state is outside the tube: widen it to hold x0 (or start "
                      "closer to x_ref(t0))")


def connecting_node_spacing(connectivity: TubeConnectivity, tau: float) -> float:
    """The largest tau / k (k = 1, 2, ...) at most SPACING_MARGIN x the spacing closing the gaps."""
    target = SPACING_MARGIN * connectivity.connected_spacing
    return float(tau if target >= tau else tau / np.ceil(tau / target))


def _gaps(c: TubeConnectivity, tau: float, binding: bool) -> Suggestion:
    proposed = connecting_node_spacing(c, tau)
    why = ("no pair may cross a gap with inter_sample=True" if binding else
           "posts may jump the gaps at the samples, but nothing holds between them")
    return Suggestion("node_spacing", (c.node_spacing,), (float(proposed),),
                      f"{c.gaps} of {c.steps} consecutive node boxes do not overlap "
                      f"(|step| up to {c.gap_ratio:.3g} x 2 delta in dimension "
                      f"{c.worst_dimension}); {why}", binding)


def _advance(posts: PostStatistics, connectivity: TubeConnectivity | None):
    """(cells advanced per step, cells needed to clear the source) per dimension."""
    need = (posts.post_cells - 1.0) / 2.0 + 1.0
    if connectivity is not None:
        return connectivity.motion_cells, need
    return posts.displacement_cells, need - 0.5


def _barely_moving(posts: PostStatistics, connectivity: TubeConnectivity | None) -> bool:
    """Along the tube (or, without one, in every dimension) a step does not clear the post."""
    advance, need = _advance(posts, connectivity)
    if not np.all(np.isfinite(need)):
        return False
    if connectivity is not None:
        main = int(np.argmax(advance))
        return bool(advance[main] < need[main])
    return not bool(np.any(advance > need))


def _tau_up(posts: PostStatistics, connectivity, tau: float, eta) -> list[Suggestion]:
    advance, need = _advance(posts, connectivity)
    need = np.where(np.isfinite(need), need, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        factors = np.where(advance > 0, (need + (0.5 if connectivity is None else 0.0))
                           / advance, np.inf)
    main = int(np.argmax(advance)) if connectivity is not None else int(np.nanargmin(factors))
    factor = float(np.clip(factors[main], *TAU_FACTOR_RANGE))
    where = "along the reference" if connectivity is not None else "per dimension"
    reason = (f"a step of tau advances {_text(advance)} cells {where} (median), not enough to "
              f"clear a post of {_text(posts.post_cells)} cells from its own cell; "
              f"{posts.self_loop_fraction:.0%} of the losing cells' usable posts hold their own "
              f"cell ({posts.stuck_cells} cells are stuck under every input)")
    return [Suggestion("tau", (tau,), (tau * factor,), reason),
            Suggestion("eta", tuple(eta), tuple(np.asarray(eta) / 2.0), "the alternative to a "
                       "longer tau: more cells per step (and 2^n times the cells)",
                       binding=False)]


def _tube_too_narrow(posts: PostStatistics, width: np.ndarray, radius: np.ndarray,
                     wide: np.ndarray) -> Suggestion:
    proposed = np.where(wide, np.maximum(radius, np.ceil(2.0 * width)), radius)
    return Suggestion("radius_cells", tuple(radius), tuple(proposed),
                      f"a post spans {_text(width)} cells (growth-bound inflation "
                      f"r'/(eta/2) = {_text(posts.inflation)} per step) of a tube "
                      f"cross-section of {_text(2 * radius + 1)} cells: widen the tube (or "
                      "shorten tau, or lower the disturbance bound)")


def _posts_leave(posts: PostStatistics, abstraction: Abstraction, radius) -> Suggestion:
    if radius is not None and np.any(posts.displacement_cells > radius):
        tau = abstraction.tau
        return Suggestion("tau", (tau,), (tau / 2.0,),
                          f"only {posts.usable_fraction:.0%} of the pairs are usable: a step "
                          f"moves {_text(posts.displacement_cells)} cells, more than the tube's "
                          f"half-width {_text(radius)}")
    spacing = _input_spacing(abstraction.inputs)
    return Suggestion("inputs", tuple(spacing), tuple(spacing / 2.0),
                      f"only {posts.usable_fraction:.0%} of the pairs are usable (their posts "
                      "leave the domain): a finer input grid offers inputs that stay")


def _finer_eta(posts: PostStatistics, eta: np.ndarray) -> Suggestion:
    coarse = posts.post_cells >= 2
    proposed = np.where(coarse, eta / 2.0, eta) if np.any(coarse) else eta / 2.0
    return Suggestion("eta", tuple(eta), tuple(proposed),
                      f"the posts of the losing cells meet losing cells (a post spans "
                      f"{_text(posts.post_cells)} cells): a finer eta tightens the rounding of "
                      "each post to whole cells")


def _input_spacing(inputs: np.ndarray) -> np.ndarray:
    """Smallest gap between distinct values of each input component (1 where there is one)."""
    spacing = []
    for column in inputs.T:
        values = np.unique(column)
        spacing.append(float(np.min(np.diff(values))) if values.size > 1 else 1.0)
    return np.array(spacing)
