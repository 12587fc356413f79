r"""Specifications as deterministic automata over named regions of the state space.

A **region** is a named union of boxes of the state space, turned into grid cells by a
cover rule: ``"inside"`` (the cells contained in a box, eq. 4.1.11: regions to visit)
or ``"meeting"`` (the cells meeting a box, eq. 4.1.12: regions to avoid). The label of
a cell, L(x2), is the set of regions whose cells hold it.

An **automaton** A = (Q, q_init, F, delta) reads one label per sample. Its edges
(q, region, q') are kept in priority order: from q, on reading L, the first edge of q
whose region is in L (or whose region is ``ANY``, "*": every label) fires; if none
does, q stays (a self-loop on every other label), so delta is total and deterministic.
The product with the abstraction (``product_synthesis``) has the states (x2, q) -- q
having read x2's label already -- and the transitions

    (x2, q) --u--> (x2', delta(q, L(x2')))   for every x2' in F2(x2, u),

starting from (x2_0, delta(q_init, L(x2_0))). Two acceptance conditions:

- ``"co_safe"`` (co-safe LTL as a DFA): some sample reaches an accepting q (then the
  task is done; nothing is promised after);
- ``"buchi"`` (recurrence): accepting q are visited infinitely often.

``avoid`` regions hold throughout (their cells are removed from the game, as
reach-avoid does): co-safe up to acceptance, Büchi for ever.

Builders: ``sequence([A, B, C], avoid)`` -- reach A, then B, then C: states 0..k, edge
(i, R_i, i + 1), accepting {k}; ``recurrence([A, B], avoid)`` -- visit A and B
infinitely often: states 0 (seek A), 1 (seek B), 2 (both seen: accepting, seek A
again), edges (0, A, 1), (1, B, 2), (2, A, 1), (2, *, 0) -- the accepting state is
left at once, so it is visited once per round; ``co_safe(automaton, regions, avoid)``
for any DFA.

What the sampled run of the true system must satisfy is checked on the regions' boxes
themselves (``run_labels``, ``accepting_visits``), not on cells: an "inside" cell lies
in its box and a state outside every "meeting" cell misses its box, so a cell word the
synthesis guarantees implies the box word for specifications that only advance on
visits (sequences, recurrence); for other automata the check on boxes shows the
difference.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from systems.abcd.grid import UniformGrid
from systems.box import Box
from systems.errors import DimensionError, ParameterError
from systems.validation import instance_of, integer, one_of

COVERS = ("inside", "meeting")
"""``Region.cover``: cells inside a box (regions to visit) or meeting it (regions to avoid)."""

ANY = "*"
"""The edge label that every label matches (an "otherwise" edge, after the others of q)."""

CONDITIONS = ("co_safe", "buchi")
"""``Specification.condition``: reach an accepting state, or visit one infinitely often."""


@dataclass(frozen=True)
class Region:
    """A named union of boxes (or of grid cells) of the state space.

    Attributes
    ----------
    name : str
    boxes : tuple of Box
        The region is their union (closed boxes).
    cover : str
        ``"inside"`` or ``"meeting"`` (``COVERS``): which cells stand for it.
    cells : ndarray of bool (num grid cells,), optional
        A region given as cells of ``grid`` instead of boxes (then ``boxes`` is empty
        and the region is the union of those closed cells).
    grid : UniformGrid, optional
        The grid of ``cells``.
    """

    name: str
    boxes: tuple = ()
    cover: str = "inside"
    cells: np.ndarray | None = None
    grid: UniformGrid | None = None

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise ParameterError("Region.name must be a non-empty string")
        one_of(self.cover, "Region.cover", COVERS)
        boxes = tuple(self.boxes)
        for box in boxes:
            instance_of(box, f"Region {self.name!r}: boxes", Box)
        object.__setattr__(self, "boxes", boxes)
        if self.cells is None:
            if not boxes:
                raise ParameterError(f"Region {self.name!r}: give boxes or cells")
            return
        instance_of(self.grid, f"Region {self.name!r}: grid (needed with cells)", UniformGrid)
        cells = np.asarray(self.cells)
        if cells.dtype != bool or cells.shape != (self.grid.num_cells,):
            raise DimensionError(f"Region {self.name!r}: cells must be a bool mask of shape "
                                 f"({self.grid.num_cells},), got {cells.dtype} {cells.shape}")
        if boxes:
            raise ParameterError(f"Region {self.name!r}: give boxes or cells, not both")
        object.__setattr__(self, "cells", cells.copy())

    def cell_mask(self, grid: UniformGrid) -> np.ndarray:
        """(num grid cells,) bool: the cells that stand for the region (its ``cover``)."""
        if self.cells is not None:
            if grid != self.grid:
                raise ParameterError(f"Region {self.name!r} is given on another grid")
            return self.cells.copy()
        mask = np.zeros(grid.num_cells, dtype=bool)
        for box in self.boxes:
            mask |= grid.cells_inside(box) if self.cover == "inside" else grid.cells_meeting(box)
        return mask

    def contains(self, points) -> np.ndarray:
        """(N,) bool: the points lie in the region itself (its boxes; or its closed cells)."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        if self.cells is not None:
            flat = self.grid.point_to_flat(points)
            return (flat >= 0) & self.cells[np.maximum(flat, 0)]
        inside = np.zeros(points.shape[0], dtype=bool)
        for box in self.boxes:
            inside |= np.asarray(box.contains(points), dtype=bool)
        return inside


@dataclass(frozen=True)
class Automaton:
    """A deterministic automaton whose edges are labelled by region names (module docstring).

    Attributes
    ----------
    num_states : int
    initial : int
    accepting : tuple of int
    edges : tuple of (int, str, int)
        (q, region name, q') in priority order.
    """

    num_states: int
    initial: int
    accepting: tuple
    edges: tuple

    def __post_init__(self):
        n = integer(self.num_states, "Automaton.num_states", lower=1)
        integer(self.initial, "Automaton.initial", lower=0, upper=n - 1)
        accepting = tuple(int(integer(q, "Automaton.accepting", lower=0, upper=n - 1))
                          for q in self.accepting)
        if not accepting:
            raise ParameterError("Automaton.accepting is empty: the specification can never "
                                 "be met; mark at least one state accepting")
        edges = []
        for edge in self.edges:
            if len(edge) != 3 or not isinstance(edge[1], str):
                raise ParameterError(f"Automaton.edges: {edge!r} is not (q, region name, q')")
            q, name, target = edge
            edges.append((int(integer(q, "Automaton.edges: q", lower=0, upper=n - 1)), name,
                          int(integer(target, "Automaton.edges: q'", lower=0, upper=n - 1))))
        object.__setattr__(self, "accepting", accepting)
        object.__setattr__(self, "edges", tuple(edges))

    @property
    def region_names(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(name for _, name, _ in self.edges if name != ANY))

    def accepting_mask(self) -> np.ndarray:
        mask = np.zeros(self.num_states, dtype=bool)
        mask[list(self.accepting)] = True
        return mask

    def successor_table(self, labels: np.ndarray, names: Sequence[str]) -> np.ndarray:
        """(num_states, N) int: delta(q, L_k) for labels (N, R) bool over regions ``names``."""
        labels = np.asarray(labels, dtype=bool)
        column = {name: k for k, name in enumerate(names)}
        table = np.repeat(np.arange(self.num_states)[:, None], labels.shape[0], axis=1)
        fired = np.zeros(table.shape, dtype=bool)
        for q, name, target in self.edges:
            matches = np.ones(labels.shape[0], dtype=bool) if name == ANY \
                else labels[:, column[name]]
            hit = matches & ~fired[q]
            table[q, hit] = target
            fired[q] |= hit
        return table

    def run(self, labels: np.ndarray, names: Sequence[str]) -> np.ndarray:
        """(N,) int: the states after reading each label of a word (N, R), from ``initial``."""
        table = self.successor_table(labels, names)
        states = np.empty(table.shape[1], dtype=np.int64)
        q = self.initial
        for k in range(table.shape[1]):
            q = int(table[q, k])
            states[k] = q
        return states


@dataclass(frozen=True)
class Specification:
    """An automaton, its regions, an acceptance condition and the regions avoided throughout.

    Attributes
    ----------
    automaton : Automaton
    regions : tuple of Region
        Every region an edge names (and no other name twice).
    condition : str
        ``"co_safe"`` or ``"buchi"`` (``CONDITIONS``).
    avoid : tuple of Region
        Never entered (their cells are removed from the game); usually ``cover="meeting"``.
    description : str
    order : tuple of str
        For sequences and recurrence: the region names in the order they are visited (a
        round, for recurrence), which the run check matches greedily without the automaton;
        empty for a general automaton.
    """

    automaton: Automaton
    regions: tuple
    condition: str = "co_safe"
    avoid: tuple = ()
    description: str = ""
    order: tuple = ()
    names: tuple = field(init=False)

    def __post_init__(self):
        instance_of(self.automaton, "Specification.automaton", Automaton)
        one_of(self.condition, "Specification.condition", CONDITIONS)
        regions = tuple(self.regions)
        avoid = tuple(self.avoid)
        for region in regions + avoid:
            instance_of(region, "Specification: regions and avoid", Region)
        names = tuple(r.name for r in regions)
        if len(set(names)) != len(names):
            raise ParameterError(f"Specification: region names repeat: {names}")
        missing = [n for n in self.automaton.region_names if n not in names]
        if missing:
            raise ParameterError(f"Specification: the automaton's edges name regions {missing} "
                                 f"that are not given (regions: {names}); add them")
        unknown = [n for n in self.order if n not in names]
        if unknown:
            raise ParameterError(f"Specification.order names regions {unknown} that are not "
                                 f"given (regions: {names})")
        object.__setattr__(self, "regions", regions)
        object.__setattr__(self, "avoid", avoid)
        object.__setattr__(self, "order", tuple(self.order))
        object.__setattr__(self, "names", names)

    @property
    def num_states(self) -> int:
        return self.automaton.num_states

    def cell_labels(self, grid: UniformGrid, flat) -> np.ndarray:
        """(N, R) bool: the label L(x2) of grid cells ``flat`` (their regions' cell masks)."""
        flat = np.asarray(flat, dtype=np.int64)
        return np.stack([r.cell_mask(grid)[flat] for r in self.regions], axis=1) \
            if self.regions else np.zeros((flat.size, 0), dtype=bool)

    def avoid_mask(self, grid: UniformGrid) -> np.ndarray:
        """(num grid cells,) bool: the cells of every avoided region."""
        mask = np.zeros(grid.num_cells, dtype=bool)
        for region in self.avoid:
            mask |= region.cell_mask(grid)
        return mask

    def point_labels(self, points) -> np.ndarray:
        """(N, R) bool: which regions (their boxes, not cells) hold each state."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        if not self.regions:
            return np.zeros((points.shape[0], 0), dtype=bool)
        return np.stack([r.contains(points) for r in self.regions], axis=1)

    def in_avoid(self, points) -> np.ndarray:
        """(N,) bool: the states lie in an avoided region (its boxes)."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        out = np.zeros(points.shape[0], dtype=bool)
        for region in self.avoid:
            out |= region.contains(points)
        return out


def sequence(regions: Sequence[Region], avoid: Sequence[Region] = (),
             description: str = "") -> Specification:
    """Reach ``regions[0]``, then ``regions[1]``, ... in order, avoiding ``avoid`` throughout."""
    regions = tuple(regions)
    if not regions:
        raise ParameterError("sequence: give at least one region to reach")
    k = len(regions)
    names = [r.name for r in regions]
    unique = tuple({r.name: r for r in regions}.values())
    automaton = Automaton(k + 1, 0, (k,), tuple((i, names[i], i + 1) for i in range(k)))
    return Specification(automaton, unique, "co_safe", tuple(avoid),
                         description or "reach " + ", then ".join(names), tuple(names))


def recurrence(regions: Sequence[Region], avoid: Sequence[Region] = (),
               description: str = "") -> Specification:
    """Visit every region of ``regions`` infinitely often (in cyclic order), avoiding ``avoid``.

    States 0..k-1 seek region i; state k (accepting: a full round done) seeks region 0
    again and is left at once; edges (i, R_i, i + 1) for i < k, then (k, R_0, 1) and
    (k, ANY, 0): q = k holds exactly at the samples that end a round.
    """
    regions = tuple(regions)
    if not regions:
        raise ParameterError("recurrence: give at least one region to visit")
    k = len(regions)
    names = [r.name for r in regions]
    edges = tuple((i, names[i], i + 1) for i in range(k)) + ((k, names[0], 1 if k > 1 else k),
                                                             (k, ANY, 0))
    unique = tuple({r.name: r for r in regions}.values())
    return Specification(Automaton(k + 1, 0, (k,), edges), unique, "buchi", tuple(avoid),
                         description or "visit " + " and ".join(names) + " infinitely often",
                         tuple(names))


def co_safe(automaton: Automaton, regions: Sequence[Region], avoid: Sequence[Region] = (),
            description: str = "") -> Specification:
    """A co-safe specification given as a DFA over ``regions`` (reach an accepting state)."""
    return Specification(automaton, tuple(regions), "co_safe", tuple(avoid), description)
