r"""An independent soundness check of a synthesized controller: sample, integrate finely, compare.

``verify_controller`` draws points in winning cells -- uniformly inside, and
on the cells' corners (the closed cell is what the abstraction covers) --
applies the controller's input for the cell (for a set-valued safety
controller, a random allowed input), and integrates the *true* disturbed
dynamics x' = f(x, u) + w over one sampling time with a fine RK4 whose step
is halved until two resolutions agree to ``tolerance_cells`` cell widths
(Richardson estimate |x_S - x_2S| / 15). Nothing of the abstraction is used:
neither its RK4 successor, nor its growth bound, nor its post boxes.

Disturbances (eq. 4.0.1, |w_i| <= W_i), in turn per sample: a constant vertex
of the box, a vertex redrawn on each of ``disturbance_pieces`` pieces of tau
(bang-bang), and a uniform draw on each piece.

What is checked, per specification (``controller`` module docstring):

- every successor lies in the domain, outside the avoid set, in a winning cell;
- reach: from a cell of value V > 0, a cell of value < V;
- reach-and-stay: from a value-0 cell, a value-0 cell;
- between samples (when the controller claims it, ``inter_sample``): every
  state of the fine integration lies in the domain and outside the avoid set.
  The between-samples count is measured (``between_samples_violations``) in
  either case, so a controller without the claim shows what it would miss.

An automaton-carrying controller (``ProductController``) is checked on its
specification itself instead: whole sampled runs, judged from the states on the
regions' boxes (``verify_specification``; pass ``specification=``).

Every random draw comes from the given seeded Generator.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from systems.abcd.abstraction import Abstraction
from systems.abcd.cells import CellSet, cell_set
from systems.abcd.controller import Controller
from systems.abcd.grid import UniformGrid
from systems.abcd.product_controller import ProductController
from systems.abcd.successor import rk4_step
from systems.abcd.synthesis import STAY_SPECIFICATIONS
from systems.abcd.verify_specification import SpecificationVerification, verify_specification
from systems.errors import (
    DimensionError,
    IdentityMismatchError,
    ParameterError,
    SolverFailedError,
)
from systems.plants.plant import Plant
from systems.validation import finite_array, instance_of, integer, positive_integer, real

KINDS = ("outside_domain", "in_avoid", "left_winning", "value_not_lower", "left_goal",
         "between_samples_outside_domain", "between_samples_in_avoid")
"""Violation kinds, most specific first for a successor."""


@dataclass(frozen=True)
class VerificationOptions:
    """Attributes
    ----------
    corner_fraction : float
        Share of the points put on a random corner of their cell (in [0, 1]).
    disturbance_pieces : int
        w is piecewise constant on this many equal pieces of tau.
    initial_substeps : int
        Fine RK4 steps per tau to start from (a multiple of the pieces is used).
    tolerance_cells : float
        Accepted integration error, in cell widths (> 0).
    max_substeps : int
        Refinement stops here; not converged by then raises SolverFailedError.
    chunk : int
        Points integrated at once.
    inter_sample : bool, optional
        Count between-samples states as violations; default: what the
        controller claims (``Controller.inter_sample``).
    examples : int
        Violations kept with their points.
    """

    corner_fraction: float = 0.5
    disturbance_pieces: int = 4
    initial_substeps: int = 64
    tolerance_cells: float = 1e-6
    max_substeps: int = 1 << 14
    chunk: int = 4096
    inter_sample: bool | None = None
    examples: int = 10

    def __post_init__(self):
        real(self.corner_fraction, "VerificationOptions.corner_fraction", lower=0.0, upper=1.0)
        for name in ("disturbance_pieces", "initial_substeps", "max_substeps", "chunk"):
            positive_integer(getattr(self, name), f"VerificationOptions.{name}")
        real(self.tolerance_cells, "VerificationOptions.tolerance_cells", lower=0.0,
             lower_open=True)
        integer(self.examples, "VerificationOptions.examples", lower=0)


@dataclass(frozen=True)
class Violation:
    """One failed check: the source cell and point, the input, the offending state."""

    kind: str
    cell: int
    point: np.ndarray
    input: np.ndarray
    state: np.ndarray
    disturbance: str


@dataclass(frozen=True)
class VerificationResult:
    """What ``verify_controller`` found.

    ``checked`` successors were computed (one per sample); ``violations``
    counts the samples with a failed guarantee, ``by_kind`` each kind (a
    sample can fail several); ``offending_cells`` are their source cells
    (flat indices). ``between_samples_violations`` is measured whether or not
    the controller claims the property (``inter_sample_checked``).
    """

    specification: str
    checked: int
    violations: int
    by_kind: dict
    offending_cells: np.ndarray
    examples: tuple[Violation, ...]
    between_samples_violations: int
    inter_sample_checked: bool
    substeps: int
    integration_error_cells: float
    tolerance_cells: float
    disturbance_bound: np.ndarray
    seconds: float

    @property
    def passed(self) -> bool:
        return self.violations == 0

    def summary(self) -> str:
        """E.g. "violations: 0 of 2000 (fine RK4, 128 steps per tau, error <= 1e-06 cells)"."""
        return (f"violations: {self.violations} of {self.checked} (fine RK4, {self.substeps} "
                f"steps per tau, error <= {self.tolerance_cells:.0e} cells"
                + (", between samples checked" if self.inter_sample_checked else "") + ")")


def verify_controller(plant: Plant, abstraction_or_grid: Abstraction | UniformGrid,
                      controller: Controller | ProductController, samples: int = 2000,
                      disturbance=None, *, avoid=None, rng: np.random.Generator | None = None,
                      options=None, specification=None
                      ) -> VerificationResult | SpecificationVerification:
    """Check ``controller`` on ``plant`` by fine simulation from sampled points (module docstring).

    Parameters
    ----------
    plant : Plant
    abstraction_or_grid : Abstraction or UniformGrid
        With an abstraction, its domain and avoid cells are the sets checked;
        with a grid (the controller's), the domain is the whole grid.
    controller : Controller
    samples : int
        Points drawn (cells with replacement among those that need an input).
    disturbance : ndarray (n,), optional
        W >= 0 of eq. (4.0.1); None for w = 0.
    avoid : bool mask over the grid's cells or flat indices, optional
        Cells never to be entered (default: the abstraction's avoid cells).
    rng : numpy Generator, optional
        Default ``np.random.default_rng(0)``.
    options : VerificationOptions, optional
        (``SpecificationVerificationOptions`` for a ``ProductController``.)
    specification : Specification, optional
        A ``ProductController``'s specification: then ``samples`` whole runs are checked
        against it (``verify_specification``) and its result returned.
    """
    if isinstance(controller, ProductController):
        if specification is None:
            raise ParameterError("verify_controller: an automaton-carrying controller is "
                                 "checked on its specification; pass specification=")
        return verify_specification(plant, controller, specification, samples, disturbance,
                                    rng=rng, options=options)
    start = time.perf_counter()
    instance_of(plant, "verify_controller: plant", Plant)
    instance_of(controller, "verify_controller: controller", Controller)
    options = VerificationOptions() if options is None else instance_of(
        options, "verify_controller: options", VerificationOptions)
    samples = positive_integer(samples, "verify_controller: samples")
    rng = np.random.default_rng(0) if rng is None else instance_of(
        rng, "verify_controller: rng", np.random.Generator)
    domain, avoid_set = _sets(abstraction_or_grid, controller, avoid)
    grid = controller.grid
    W = np.zeros(grid.dim) if disturbance is None else finite_array(
        disturbance, "verify_controller: disturbance", shape=(grid.dim,))
    if np.any(W < 0):
        raise DimensionError(f"verify_controller: disturbance must be >= 0, got {W.tolist()}")
    if controller.grid.dim != plant.n or controller.inputs.shape[1] != plant.m:
        raise DimensionError(f"verify_controller: the controller is for n = {grid.dim}, m = "
                             f"{controller.inputs.shape[1]}; {plant.name} has n = {plant.n}, "
                             f"m = {plant.m}")
    check_between = controller.inter_sample if options.inter_sample is None \
        else bool(options.inter_sample)
    tally = _Tally(options.examples)
    substeps, error = 0, 0.0
    draws = _draw(controller, samples, W, options, rng)
    for first in range(0, samples, options.chunk):
        part = {key: value[first:first + options.chunk] for key, value in draws.items()}
        steps, err = _check_chunk(plant, controller, domain, avoid_set, W, part, options,
                                  check_between, tally)
        substeps, error = max(substeps, steps), max(error, err)
    return VerificationResult(
        controller.specification, samples, tally.failed_samples, dict(tally.by_kind),
        np.unique(np.array(tally.cells, dtype=np.int64)), tuple(tally.examples),
        tally.between, check_between, substeps, error, float(options.tolerance_cells), W,
        time.perf_counter() - start)


def _sets(abstraction_or_grid, controller: Controller, avoid) -> tuple[CellSet, CellSet]:
    grid = controller.grid
    if isinstance(abstraction_or_grid, Abstraction):
        a = abstraction_or_grid
        if a.grid != grid or a.tau != controller.tau or a.inputs.shape != \
                controller.inputs.shape or not np.array_equal(a.inputs, controller.inputs):
            raise IdentityMismatchError("verify_controller: the controller was not synthesized "
                                        "on this abstraction (grid, tau or inputs differ)",
                                        ("grid", "tau", "inputs"))
        domain = a.domain_set()
        if avoid is None:
            avoid = a.domain_cells[a.avoid_cells]
    else:
        instance_of(abstraction_or_grid, "verify_controller: abstraction_or_grid",
                    (Abstraction, UniformGrid))
        if abstraction_or_grid != grid:
            raise IdentityMismatchError("verify_controller: the grid is not the controller's",
                                        ("grid",))
        domain = cell_set(grid, None, "domain", True)
    return domain, cell_set(grid, avoid, "verify_controller: avoid", False)


def _draw(controller: Controller, samples: int, W, options, rng) -> dict:
    """Source cells, points, inputs and disturbance kinds of every sample."""
    grid = controller.grid
    needs = np.ones(controller.num_winning, dtype=bool)
    if controller.specification not in STAY_SPECIFICATIONS + ("safe",):
        needs = controller.value > 0
    candidates = np.flatnonzero(needs)
    if candidates.size == 0:
        raise ParameterError("verify_controller: the controller has no winning cell that "
                             "needs an input; nothing to verify")
    pos = candidates[rng.integers(0, candidates.size, size=samples)]
    cells = controller.cells[pos].astype(np.int64)
    centers = grid.centers(cells)
    corner = rng.uniform(size=samples) < options.corner_fraction
    offsets = np.where(corner[:, None], rng.choice([-0.5, 0.5], size=centers.shape),
                       rng.uniform(-0.5, 0.5, size=centers.shape))
    index = controller.input_index[pos].copy()
    for i in np.flatnonzero(controller.allowed[pos].sum(axis=1) > 1):
        index[i] = rng.choice(np.flatnonzero(controller.allowed[pos[i]]))
    kinds = np.arange(samples) % 3 if np.any(W > 0) else np.full(samples, -1)
    pieces = options.disturbance_pieces
    signs = rng.choice([-1.0, 1.0], size=(samples, pieces, grid.dim))
    signs[kinds == 0] = signs[kinds == 0][:, :1]  # one vertex for the whole interval
    uniform = rng.uniform(-1.0, 1.0, size=(samples, pieces, grid.dim))
    unit = np.where((kinds == 2)[:, None, None], uniform, signs)
    unit[kinds < 0] = 0.0
    return {"pos": pos, "cells": cells, "points": centers + offsets * grid.eta,
            "inputs": controller.inputs[index], "w": unit * W, "kinds": kinds}


_KIND_NAMES = {-1: "none", 0: "vertex", 1: "switching vertex", 2: "uniform"}


class _Tally:
    def __init__(self, examples: int):
        self.by_kind = {k: 0 for k in KINDS}
        self.cells, self.examples, self.limit = [], [], examples
        self.failed_samples, self.between = 0, 0

    def add(self, kind: str, rows: np.ndarray, part: dict, states: np.ndarray) -> None:
        self.by_kind[kind] += int(rows.size)
        for i in rows[: max(0, self.limit - len(self.examples))]:
            self.examples.append(Violation(kind, int(part["cells"][i]), part["points"][i].copy(),
                                           part["inputs"][i].copy(), states[i].copy(),
                                           _KIND_NAMES[int(part["kinds"][i])]))


def _integrate(f, x0, U, w, tau: float, substeps: int, on_step=None) -> np.ndarray:
    """RK4 with ``substeps`` steps over tau; w (P, pieces, n) piecewise constant."""
    pieces = w.shape[1]
    per_piece = substeps // pieces
    h = tau / substeps
    x = x0.copy()
    for k in range(substeps):
        w_now = w[:, k // per_piece]

        def field(X, V, w_now=w_now):
            return f(X, V) + w_now

        rk4_step(field, x, U, h)
        if on_step is not None:
            on_step(x)
    return x


def _converged(plant, part, tau, eta, options) -> tuple[int, float]:
    """Smallest S (doubling) whose x_S and x_2S agree to 15 tolerance cells; (S, error)."""
    pieces = options.disturbance_pieces
    S = pieces * max(1, -(-options.initial_substeps // pieces))
    coarse = _integrate(plant.f_batch, part["points"], part["inputs"], part["w"], tau, S)
    while True:
        fine = _integrate(plant.f_batch, part["points"], part["inputs"], part["w"], tau, 2 * S)
        error = float(np.max(np.abs(fine - coarse) / eta)) / 15.0 if fine.size else 0.0
        if error <= options.tolerance_cells:
            return 2 * S, error
        if 2 * S > options.max_substeps:
            raise SolverFailedError(
                f"verify_controller: the fine integration did not converge to "
                f"{options.tolerance_cells:g} cells with {2 * S} steps per tau (estimated error "
                f"{error:.3g} cells); raise max_substeps or tolerance_cells", "not converged")
        S, coarse = 2 * S, fine


def _check_chunk(plant, controller, domain, avoid_set, W, part, options, check_between,
                 tally) -> tuple[int, float]:
    grid = controller.grid
    S, error = _converged(plant, part, controller.tau, grid.eta, options)
    P = part["points"].shape[0]
    between_domain = np.zeros(P, dtype=bool)
    between_avoid = np.zeros(P, dtype=bool)

    def watch(x):
        flat = grid.point_to_flat(x)
        inside = flat >= 0
        between_domain[~inside] = True
        rows = np.flatnonzero(inside)
        between_domain[rows[~domain.member(flat[rows])]] = True
        if avoid_set.count:
            between_avoid[rows[avoid_set.member(flat[rows])]] = True

    x1 = _integrate(plant.f_batch, part["points"], part["inputs"], part["w"], controller.tau,
                    S, watch)
    failed = _successor_failures(controller, domain, avoid_set, part, x1, tally)
    between = between_domain | between_avoid
    tally.between += int(np.count_nonzero(between))
    if check_between:
        for kind, flags in (("between_samples_outside_domain", between_domain),
                            ("between_samples_in_avoid", between_avoid)):
            tally.add(kind, np.flatnonzero(flags), part, x1)
        failed |= between
    tally.failed_samples += int(np.count_nonzero(failed))
    tally.cells.extend(part["cells"][failed].tolist())
    return S, error


def _successor_failures(controller, domain, avoid_set, part, x1, tally) -> np.ndarray:
    """Flag each successor's failures (most specific kind first); return the failed samples."""
    flat = controller.grid.point_to_flat(x1)
    inside = flat >= 0
    in_domain = inside.copy()
    in_domain[inside] = domain.member(flat[inside])
    in_avoid = np.zeros_like(inside)
    if avoid_set.count:
        in_avoid[inside] = avoid_set.member(flat[inside])
    pos = controller.winning_index(x1)
    winning = pos >= 0
    value = np.where(winning, controller.value[np.maximum(pos, 0)], -1)
    value0 = controller.value[part["pos"]]
    spec = controller.specification
    checks = [("outside_domain", ~in_domain), ("in_avoid", in_domain & in_avoid),
              ("left_winning", in_domain & ~in_avoid & ~winning)]
    if spec != "safe":
        stay = spec in STAY_SPECIFICATIONS
        checks.append(("value_not_lower", winning & (value0 > 0) & (value >= value0)))
        if stay:
            checks.append(("left_goal", winning & (value0 == 0) & (value != 0)))
    failed = np.zeros(flat.shape, dtype=bool)
    for kind, flags in checks:
        tally.add(kind, np.flatnonzero(flags), part, x1)
        failed |= flags
    return failed
