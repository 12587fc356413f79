"""The measured effect of a suggested change: re-run abstraction + reach with one value changed.

A :class:`TuningProblem` holds what a synthesis needs -- the plant, the input
grid, the abstraction options and either a tube recipe (reference + TubeOptions)
or a fixed grid with domain and target -- so that one parameter of a
``diagnosis`` suggestion can be changed and the synthesis run again:

- ``tau``: ``AbstractionOptions.tau`` (the tube's node spacing is kept);
- ``radius_cells``, ``node_spacing``: the tube is rebuilt with the new value
  (a wider tube widens its goal box in proportion: GAMARA's goal is the last
  tube box);
- ``eta``: the tube is rebuilt with the new cell widths and the same delta
  (radius_cells rescaled); a fixed grid cannot be re-gridded (skipped);
- ``inputs``: the input grid over the plant's input box with the new spacing.

It is cheap only when small: a change whose pairs (cells x inputs) exceed
``max_pairs`` is skipped and says so, before any abstraction is computed.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from systems.abcd.controller import Controller
from systems.abcd.diagnostics.rules import PARAMETERS, MeasuredEffect, Suggestion
from systems.abcd.grid import UniformGrid
from systems.abcd.plant_abstraction import PlantAbstractionOptions, abstract_plant
from systems.abcd.synthesis import SynthesisOptions, solve_reach
from systems.abcd.tube import Tube, TubeOptions, build_tube, tube_bounding_box
from systems.box import Box
from systems.errors import ParameterError
from systems.plants.plant import Plant
from systems.trajopt.reference import Reference
from systems.validation import finite_array, instance_of, one_of, positive_integer

DEFAULT_MAX_PAIRS = 2_000_000
"""Largest cells x inputs re-run by default: a suggestion above it is not measured."""


@dataclass(frozen=True, eq=False)
class TuningProblem:
    """A synthesis that can be re-run with one parameter changed (module docstring).

    Give ``reference`` and ``tube_options`` (and optionally ``state_box``) for a
    tube workspace, or ``grid``, ``domain`` (None: the whole grid) and ``target``.
    """

    plant: Plant
    input_grid: UniformGrid
    options: PlantAbstractionOptions
    reference: Reference | None = None
    tube_options: TubeOptions | None = None
    state_box: Box | None = None
    grid: UniformGrid | None = None
    domain: np.ndarray | None = None
    target: np.ndarray | None = None
    initial_state: np.ndarray | None = None

    def __post_init__(self):
        instance_of(self.plant, "TuningProblem.plant", Plant)
        instance_of(self.input_grid, "TuningProblem.input_grid", UniformGrid)
        instance_of(self.options, "TuningProblem.options", PlantAbstractionOptions)
        tube = self.reference is not None and self.tube_options is not None
        fixed = self.grid is not None and self.target is not None
        if tube == fixed:
            raise ParameterError("TuningProblem: give either reference and tube_options (a tube) "
                                 "or grid and target (a fixed workspace), not both or neither")
        if self.initial_state is not None:
            object.__setattr__(self, "initial_state", finite_array(
                self.initial_state, "TuningProblem.initial_state", (self.plant.n,)))

    @classmethod
    def from_tube(cls, plant: Plant, tube: Tube, reference: Reference, input_grid: UniformGrid,
                  options: PlantAbstractionOptions, initial_state=None) -> TuningProblem:
        """The problem of a tube built by ``build_tube`` (its options recovered from it).

        A tube gridded on its own bounding box is rebuilt on the new one's
        (a wider tube needs a wider box); one gridded on a given X keeps X.
        """
        tube_options = tube_options_of(tube)
        bounding = tube_bounding_box(reference, tube_options)
        own_box = bool(np.allclose(tube.state_box.lower, bounding.lower, rtol=0, atol=1e-9)
                       and np.allclose(tube.state_box.upper, bounding.upper, rtol=0, atol=1e-9))
        return cls(plant, input_grid, options, reference=reference, tube_options=tube_options,
                   state_box=None if own_box else tube.state_box, initial_state=initial_state)

    @property
    def has_tube(self) -> bool:
        return self.reference is not None

    def workspace(self) -> tuple[UniformGrid, np.ndarray | None, np.ndarray]:
        """(grid, domain, target) of this problem (the tube built if it is one)."""
        if not self.has_tube:
            return self.grid, self.domain, self.target
        tube = build_tube(self.reference, self.tube_options, self.state_box)
        return tube.grid, tube.domain, tube.goal

    def changed(self, parameter: str, value) -> TuningProblem:
        """This problem with ``parameter`` set to ``value`` (ParameterError if it cannot be)."""
        one_of(parameter, "TuningProblem.changed: parameter", PARAMETERS)
        value = finite_array(value, f"TuningProblem.changed: {parameter}").reshape(-1)
        if parameter == "tau":
            abstraction = replace(self.options.abstraction, tau=float(value[0]))
            return replace(self, options=replace(self.options, abstraction=abstraction))
        if parameter == "inputs":
            return replace(self, input_grid=UniformGrid.from_box(self.plant.input_box, value))
        if not self.has_tube or parameter == "domain":
            raise ParameterError(f"TuningProblem: {parameter} can be changed only on a tube "
                                 "workspace (reference + tube_options)")
        t = self.tube_options
        if parameter == "radius_cells":  # the goal box (the last tube box) widens alike
            radius = np.rint(value).astype(np.int64)
            scale = radius / np.maximum(t.radius_cells, 1)
            options = replace(t, radius_cells=radius, goal_radius_cells=np.maximum(
                np.rint(t.goal_radius_cells * scale), 0).astype(np.int64))
        elif parameter == "node_spacing":
            options = replace(t, node_spacing=float(value[0]))
        else:  # eta: the same delta on the finer grid
            scale = t.eta / value
            options = replace(t, eta=value, radius_cells=np.rint(t.radius_cells * scale).astype(
                np.int64), goal_radius_cells=np.rint(t.goal_radius_cells * scale).astype(
                np.int64))
        return replace(self, tube_options=options)


def tube_options_of(tube: Tube) -> TubeOptions:
    """The TubeOptions that rebuild ``tube`` (eta, n_i = delta_i / eta_i, nodes, goal box)."""
    instance_of(tube, "tube_options_of: tube", Tube)
    eta = tube.grid.eta
    spacing = float(np.median(np.diff(tube.node_times))) if tube.node_times.size > 1 else 1.0
    return TubeOptions(eta=eta, radius_cells=np.rint(tube.delta / eta).astype(np.int64),
                       node_spacing=spacing, t_start=float(tube.node_times[0]),
                       t_end=float(tube.node_times[-1]),
                       goal_radius_cells=np.rint(0.5 * tube.goal_box.width / eta).astype(np.int64))


def measure_suggestion(problem: TuningProblem, suggestion: Suggestion,
                       max_pairs: int = DEFAULT_MAX_PAIRS) -> MeasuredEffect:
    """Abstraction + reach (least effort) of ``problem`` with the suggestion applied.

    Returns a :class:`MeasuredEffect`; ``skipped`` says why when the change
    cannot be expressed or exceeds ``max_pairs`` (nothing is computed then).
    """
    instance_of(problem, "measure_suggestion: problem", TuningProblem)
    instance_of(suggestion, "measure_suggestion: suggestion", Suggestion)
    max_pairs = positive_integer(max_pairs, "measure_suggestion: max_pairs")
    value = tuple(float(v) for v in suggestion.proposed)
    try:
        changed = problem.changed(suggestion.parameter, value)
        grid, domain, target = changed.workspace()
    except ParameterError as error:
        return MeasuredEffect(suggestion.parameter, value, skipped=str(error))
    cells = grid.num_cells if domain is None else int(np.count_nonzero(domain))
    pairs = cells * changed.input_grid.num_cells
    if pairs > max_pairs:
        return MeasuredEffect(suggestion.parameter, value, cells=cells,
                              skipped=f"{pairs:,} pairs exceed max_pairs = {max_pairs:,}")
    return solve_changed(changed, grid, domain, target, suggestion.parameter, value)


def solve_changed(problem: TuningProblem, grid: UniformGrid, domain, target, parameter: str,
                  value: tuple[float, ...]) -> MeasuredEffect:
    """Abstraction + reach on one workspace; the counts of a :class:`MeasuredEffect`."""
    start = time.perf_counter()
    abstraction = abstract_plant(problem.plant, grid, problem.input_grid, problem.options,
                                 domain=domain)
    least_effort = SynthesisOptions(input_cost=np.sum(abstraction.inputs**2, axis=1))
    result = solve_reach(abstraction, target, options=least_effort)
    seconds = time.perf_counter() - start
    wins, v0 = None, -1
    if problem.initial_state is not None:
        controller = Controller.from_synthesis(abstraction, result)
        v0 = int(controller.lookup(problem.initial_state[None, :])[2][0])
        wins = v0 >= 0
    return MeasuredEffect(parameter, value, cells=abstraction.num_cells,
                          winning=result.num_winning, initial_wins=wins, initial_value=v0,
                          seconds=seconds)


__all__ = ["DEFAULT_MAX_PAIRS", "TuningProblem", "measure_suggestion", "solve_changed",
           "tube_options_of"]
