r"""Why a synthesis wins too little, measured on the abstraction, and which parameter to change.

A reach game grows the winning set Y layer by layer: a cell joins when some
input's post F2(x2, u) lies inside Y (eq. 4.1.26). Three things stop it, and
each is visible in the stored abstraction (``measures``):

- **the post holds its own cell** (tau too small): the post is
  c' + [-r' - z, r' + z] around the nominal successor c' = phi(tau, c, u) with
  r' = beta(eta/2 + z, u). If c' moves less than about half the post's width,
  the post holds the source cell, which is not in Y yet, so the cell never
  joins;
- **the post is too wide for the workspace** (tube too narrow, tau or W too
  large): the growth-bound inflation per step r'_i / (eta_i / 2), about
  e^{L tau} plus 2 W_i tau / eta_i from the disturbance, makes a post span a
  large part of the tube's cross-section 2 n_i + 1 cells, so posts leave the
  domain (F2 = empty) or meet losing cells;
- **the workspace is broken**: consecutive node boxes x_ref(t_k) +- delta of a
  tube that do not overlap (|x_ref(t_{k+1}) - x_ref(t_k)|_i > 2 delta_i) leave
  gaps at the chosen node spacing. Posts may jump a gap at the samples, but
  nothing holds between them, and with ``inter_sample=True`` no pair crosses it.

:func:`diagnose_synthesis` measures these from the abstraction, the synthesis
result and, if given, the tube, the reference and the initial state, names the
binding parameter with a value to try (``rules``) and logs its
messages: warnings when the initial state loses or the winning set is small.
``systems.abcd.diagnostics.tuning.measure_suggestion`` re-runs a small abstraction with a
suggested value and the effect is attached with :meth:`with_measured`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace

import numpy as np

from systems.abcd.abstraction import Abstraction
from systems.abcd.diagnostics.measures import (
    InitialStateReport,
    PostStatistics,
    TubeConnectivity,
    initial_state_report,
    post_statistics,
    tube_connectivity,
)
from systems.abcd.diagnostics.rules import MeasuredEffect, Suggestion, suggestions_for
from systems.abcd.synthesis import SynthesisResult
from systems.abcd.tube import Tube
from systems.errors import DimensionError
from systems.trajopt.reference import Reference
from systems.validation import finite_array, instance_of, positive_integer, real

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class DiagnosticsOptions:
    """Attributes
    ----------
    small_fraction : float
        A winning set below this fraction of the domain counts as small (in [0, 1]).
    self_loop_fraction : float
        tau is named when at least this fraction of the losing cells' usable
        posts hold their own cell, or of the losing cells is stuck (every
        usable post holds it), in [0, 1].
    chunk_pairs : int
        (cell, input) pairs examined at once.
    """

    small_fraction: float = 0.5
    self_loop_fraction: float = 0.5
    chunk_pairs: int = 1 << 20

    def __post_init__(self):
        for name in ("small_fraction", "self_loop_fraction"):
            object.__setattr__(self, name, real(getattr(self, name), f"DiagnosticsOptions.{name}",
                                                lower=0.0, upper=1.0))
        object.__setattr__(self, "chunk_pairs", positive_integer(
            self.chunk_pairs, "DiagnosticsOptions.chunk_pairs"))


@dataclass(frozen=True)
class SynthesisDiagnostics:
    """What limited a reach synthesis, and what to change (see the module docstring).

    Attributes
    ----------
    num_cells, num_winning, num_goal : int
        Domain cells, winning cells (goal included), goal cells.
    layers : int
        Fixed-point iterations; ``cells_per_layer[k]`` cells joined at layer k.
    small : bool
        The winning set is below ``DiagnosticsOptions.small_fraction`` of the domain.
    posts, tube, initial
        The measurements (``measures``); tube and initial are None
        when not given.
    suggestions : tuple of Suggestion
        Binding ones first; ``binding`` names the first one's parameter.
    messages : tuple of str
        The lines logged.
    measured : tuple of MeasuredEffect
        Suggestions re-run by ``systems.abcd.diagnostics.tuning``.
    """

    num_cells: int
    num_winning: int
    num_goal: int
    layers: int
    cells_per_layer: np.ndarray
    small: bool
    posts: PostStatistics
    tube: TubeConnectivity | None
    initial: InitialStateReport | None
    suggestions: tuple[Suggestion, ...]
    messages: tuple[str, ...]
    measured: tuple[MeasuredEffect, ...] = field(default_factory=tuple)

    @property
    def winning_fraction(self) -> float:
        return self.num_winning / max(self.num_cells, 1)

    @property
    def binding(self) -> str | None:
        """The parameter to change first; None when nothing limits this synthesis."""
        return next((s.parameter for s in self.suggestions if s.binding), None)

    def with_measured(self, effects) -> SynthesisDiagnostics:
        """A copy with measured effects attached (each also logged)."""
        effects = tuple(instance_of(e, "with_measured: effect", MeasuredEffect) for e in effects)
        for effect in effects:
            _log.info("synthesis diagnostics: measured %s", effect.describe())
        return replace(self, measured=effects)

    def summary(self) -> str:
        """Every message and measured effect, one per line."""
        return "\n".join(list(self.messages) + [f"measured: {e.describe()}"
                                                for e in self.measured])


def diagnose_synthesis(abstraction: Abstraction, result: SynthesisResult, *,
                       initial_state=None, tube: Tube | None = None,
                       reference: Reference | None = None, disturbance_bound=None,
                       options: DiagnosticsOptions | None = None) -> SynthesisDiagnostics:
    """Measure why ``result`` wins what it wins on ``abstraction`` and name what to change.

    Parameters
    ----------
    abstraction, result
        An abstraction and a reach result solved on it (``solve_reach``).
    initial_state : array_like (n,), optional
        Reported on: its cell, its value, what each input's post does.
    tube : Tube, optional
        The workspace of the abstraction (connectivity, width in cells).
    reference : Reference, optional
        With a tube: the share of the dense reference outside the tube.
    disturbance_bound : array_like (n,), optional
        W, to state the disturbance's share of a post (2 W tau / eta cells).
    options : DiagnosticsOptions, optional

    Returns
    -------
    SynthesisDiagnostics
        Its messages are also logged (warnings when the initial state loses
        or the winning set is small, else info).
    """
    instance_of(abstraction, "diagnose_synthesis: abstraction", Abstraction)
    instance_of(result, "diagnose_synthesis: result", SynthesisResult)
    options = DiagnosticsOptions() if options is None else instance_of(
        options, "diagnose_synthesis: options", DiagnosticsOptions)
    if result.winning.shape != (abstraction.num_cells,):
        raise DimensionError(f"diagnose_synthesis: the result has {result.winning.size} cells, "
                             f"the abstraction {abstraction.num_cells}; pass the result solved "
                             "on this abstraction")
    n = abstraction.grid.dim
    w = None if disturbance_bound is None else finite_array(
        disturbance_bound, "diagnose_synthesis: disturbance_bound", (n,))
    if tube is not None:
        instance_of(tube, "diagnose_synthesis: tube", Tube)
        if tube.grid.dim != n:
            raise DimensionError(f"diagnose_synthesis: the tube has dimension {tube.grid.dim}, "
                                 f"the abstraction {n}")
    posts = post_statistics(abstraction, result, options.chunk_pairs)
    connectivity = None if tube is None else tube_connectivity(tube, abstraction.tau,
                                                                   reference)
    initial = None if initial_state is None else initial_state_report(
        abstraction, result,
        finite_array(initial_state, "diagnose_synthesis: initial_state", (n,)))
    small = result.num_winning < options.small_fraction * abstraction.num_cells
    suggestions = suggestions_for(abstraction, posts, connectivity, initial, tube, small,
                                  options.self_loop_fraction)
    diagnostics = SynthesisDiagnostics(
        num_cells=abstraction.num_cells, num_winning=result.num_winning,
        num_goal=result.num_goal, layers=int(result.iterations),
        cells_per_layer=np.bincount(result.value[result.winning],
                                    minlength=result.iterations + 1),
        small=bool(small), posts=posts, tube=connectivity, initial=initial,
        suggestions=tuple(suggestions), messages=())
    diagnostics = replace(diagnostics, messages=tuple(_messages(diagnostics, abstraction, w)))
    worried = small or (initial is not None and not initial.wins)
    for line in diagnostics.messages:
        (_log.warning if worried else _log.info)("synthesis diagnostics: %s", line)
    return diagnostics


def _vector(values) -> str:
    return "(" + ", ".join(f"{v:.3g}" for v in np.asarray(values, dtype=float)) + ")"


def _messages(d: SynthesisDiagnostics, abstraction: Abstraction, w) -> list[str]:
    p = d.posts
    last = d.cells_per_layer[-3:].tolist()
    lines = [f"winning: {d.num_winning} of {d.num_cells} domain cells "
             f"({d.winning_fraction:.1%}), {d.num_goal} of them goal cells; the fixed point grew "
             f"{d.layers} layer{'' if d.layers == 1 else 's'} (cells added by the last three: "
             f"{last})"]
    disturbance = ""
    if w is not None:
        disturbance = (f"; the disturbance alone adds 2 W tau / eta = "
                       f"{_vector(2 * w * abstraction.tau / abstraction.grid.eta)} cells")
    lines.append(
        f"posts of the {p.over} ({p.cells}): growth-bound inflation per step r'/(eta/2) = "
        f"{_vector(p.inflation)}{disturbance}; the narrowest post spans {_vector(p.bound_cells)} "
        f"cells by its growth bound, a usable one {_vector(p.post_cells)} cells "
        f"(median) and its centre moves {_vector(p.displacement_cells)} cells per step "
        f"(tau = {abstraction.tau:g} s); {p.usable_fraction:.1%} of the pairs are usable, "
        f"{p.self_loop_fraction:.1%} of those hold their own cell; {p.stuck_cells} cells are "
        f"stuck on their own cell under every input, {p.no_input_cells} have no usable input")
    if d.tube is not None:
        lines.append(_tube_message(d.tube))
    if d.initial is not None:
        lines.append(_initial_message(d.initial))
    lines += [s.describe() for s in d.suggestions]
    if not any(s.binding for s in d.suggestions):
        lines.append("no parameter binds: "
                     + ("the winning set is not small" if d.initial is None else
                        "the initial state wins and the winning set is not small"))
    return lines


def _tube_message(t: TubeConnectivity) -> str:
    outside = "" if np.isnan(t.reference_outside) else (
        f"; the reference is outside the tube on {t.reference_outside:.1%} of its window")
    state = "connected" if t.connected else (
        f"NOT connected: {t.gaps} of {t.steps} consecutive node boxes do not overlap (worst "
        f"|step| / (2 delta) = {t.gap_ratio:.3g} in dimension {t.worst_dimension}; they would "
        f"overlap at a node spacing <= {t.connected_spacing:.3g} s)")
    return (f"tube at node spacing {t.node_spacing:g} s: {state}{outside}; along it a step "
            f"of tau advances {_vector(t.motion_cells)} cells (median)")


def _initial_message(i: InitialStateReport) -> str:
    x = _vector(i.state)
    if not i.in_domain:
        return f"initial state {x} is outside the domain"
    if i.wins:
        return f"initial state {x} wins with V = {i.value} samples"
    return (f"initial state {x} loses: of its cell's inputs, {i.inputs_leaving} lead out of the "
            f"domain, {i.inputs_self_loop} keep a post holding its own cell, "
            f"{i.inputs_meeting_losing} meet losing cells; the nearest winning cell is "
            f"{i.nearest_winning_cells} cells away")
