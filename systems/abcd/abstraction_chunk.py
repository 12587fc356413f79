"""One chunk of Algorithm 4: post boxes (a pure task), then avoid set, between samples, domain.

``compute_posts(PostTask)`` is the per-(cell, input) computation -- successor,
growth-bound spread, post box -- for a block of domain cells and every input:
by the compiled kernel (``kernels.compiled_field``) or by numpy (``successor``, ``posts``),
with the same answer pair for pair. It is a pure function of its task, so
any ``concurrent.futures.Executor`` can run it (``distribute``).
``ChunkWork.fill`` then applies, in the calling process, what needs the
domain: the avoid sources, the between-samples check and the posts leaving
the domain (Algorithm 4, lines 2-9), and writes the abstraction's arrays.
The translation-invariance shortcut (``posts.ClassTable``) fills its chunks
in process: its work is per class, not per cell.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from systems.abcd.between_samples import hulls_and_displacements, pieces_pass
from systems.abcd.grid import UniformGrid
from systems.abcd.kernels.compiled_field import run_posts
from systems.abcd.kernels.numba_threads import PARALLEL_LOCK
from systems.abcd.kernels.tally_kernel import tally
from systems.abcd.posts import exact_post_boxes, recompute_pairs, store_exact, table_posts
from systems.abcd.region import DomainRegion
from systems.abcd.successor import BatchVectorField, successor_displacements


class Stats:
    """Running totals of a computation: transitions and the post offset bounds (live posts)."""

    def __init__(self, n: int):
        self.transitions = 0
        self.offset_min = np.zeros(n, dtype=np.int64)
        self.offset_max = np.zeros(n, dtype=np.int64)

    def add(self, off: np.ndarray, ext: np.ndarray) -> None:
        """Close final posts (C, M, n): zero the offsets of empty ones, count the transitions,
        widen the offset bounds (``kernels.tally_kernel.tally``)."""
        n = off.shape[-1]
        with PARALLEL_LOCK:
            self.transitions += int(tally(off.reshape(-1, n), ext.reshape(-1, n),
                                          self.offset_min, self.offset_max))


@dataclass(frozen=True, eq=False)
class PostTask:
    """Everything the posts of one block of cells need (small, picklable).

    ``cells`` are flat grid indices; ``skip`` marks avoid sources (their F2 is
    empty, nothing is integrated); ``interval`` (M, S, n) asks for the
    between-samples hulls too; ``compiled`` selects the kernel.
    """

    field: BatchVectorField
    grid: UniformGrid
    inputs: np.ndarray
    cells: np.ndarray
    skip: np.ndarray
    spread: np.ndarray
    z: np.ndarray
    interval: np.ndarray | None
    tau: float
    substeps: int
    chunk_pairs: int
    compiled: bool


@dataclass(frozen=True, eq=False)
class PostChunk:
    """Posts of a task: offsets (C, M, n) int16, extents (C, M, n) uint16, hulls or None."""

    offset: np.ndarray
    extent: np.ndarray
    hull: tuple[np.ndarray, np.ndarray] | None


def compute_posts(task: PostTask, off: np.ndarray | None = None,
                  ext: np.ndarray | None = None) -> PostChunk:
    """The post boxes of ``task.cells`` under every input (module docstring).

    ``off``, ``ext`` (C, M, n) int16 / uint16, if given, receive them (no copy).
    """
    grid, inputs = task.grid, task.inputs
    k = grid.flat_to_multi(task.cells)
    C, M, n = k.shape[0], inputs.shape[0], grid.dim
    if off is None:
        off = np.zeros((C, M, n), dtype=np.int16)
        ext = np.zeros((C, M, n), dtype=np.uint16)
    if task.compiled:
        ties = run_posts(task.field, grid, k, task.skip, inputs, task.spread, task.tau,
                         task.substeps, off.reshape(C * M, n), ext.reshape(C * M, n))
        if ties.size:
            centers = grid.origin + k * grid.eta
            recompute_pairs(task.field, grid, inputs, k, centers, ties // M, ties % M,
                            task.spread, task.tau, task.substeps, task.chunk_pairs, off, ext)
        return PostChunk(off, ext, None)
    off[...] = 0
    ext[...] = 0
    hull = None
    if task.interval is not None:
        hull = (np.zeros((C, M, n)), np.zeros((C, M, n)))
    live = np.flatnonzero(~task.skip)
    if live.size == 0:
        return PostChunk(off, ext, hull)
    centers = grid.origin + k[live] * grid.eta
    if task.interval is not None:
        low, high, displacement = hulls_and_displacements(
            task.field, centers, inputs, task.tau, task.substeps, task.interval, task.z,
            task.chunk_pairs)
        hull[0][live], hull[1][live] = low, high
    else:
        displacement = successor_displacements(task.field, centers, inputs, task.tau,
                                               task.substeps, task.chunk_pairs)
    lo, e = exact_post_boxes(grid, centers, displacement, task.spread)
    live_off = np.empty((live.size, M, n), dtype=np.int16)
    live_ext = np.empty((live.size, M, n), dtype=np.uint16)
    store_exact(live_off, live_ext, lo - k[live][:, None, :], e)
    off[live], ext[live] = live_off, live_ext
    return PostChunk(off, ext, hull)


@dataclass
class ChunkWork:
    """What every chunk of Algorithm 4 needs, and where it writes."""

    f: BatchVectorField
    grid: UniformGrid
    inputs: np.ndarray
    domain_cells: np.ndarray
    avoid_of_domain: np.ndarray
    region: DomainRegion
    table: object
    spread: np.ndarray
    interval: np.ndarray | None
    z: np.ndarray
    radii: np.ndarray
    options: object
    offset: np.ndarray
    extent: np.ndarray
    stats: Stats
    compiled: bool = False

    def task(self, local: np.ndarray) -> PostTask:
        """The pure part of the chunk ``local`` (positions in ``domain_cells``)."""
        o = self.options
        return PostTask(self.f, self.grid, self.inputs, self.domain_cells[local].astype(np.int64),
                        self.avoid_of_domain[local], self.spread, self.z, self.interval, o.tau,
                        o.substeps, o.chunk_pairs, self.compiled)

    def fill(self, local: np.ndarray, chunk: PostChunk | None = None) -> None:
        """Lines 2-9 of Algorithm 4 for the domain cells ``local`` and every input.

        ``chunk`` holds the posts computed by ``compute_posts(self.task(local))``
        (possibly elsewhere); None computes them here (or reads the class table).
        """
        grid, M, n = self.grid, self.inputs.shape[0], self.grid.dim
        k = grid.flat_to_multi(self.domain_cells[local])
        centers = grid.origin + k * grid.eta
        rows = slice(local[0] * M, (local[-1] + 1) * M)
        off = self.offset[rows].reshape(local.size, M, n)
        ext = self.extent[rows].reshape(local.size, M, n)
        if self.table is not None:
            table_posts(self.table, grid, local, k, centers, self.spread, off, ext, self.f,
                        self.inputs, self.options)
            hull = self.table.hulls(local, centers)
        elif chunk is None:
            hull = compute_posts(self.task(local), off, ext).hull
        else:
            off[...], ext[...] = chunk.offset, chunk.extent
            hull = chunk.hull
        ext[self.avoid_of_domain[local]] = 0
        if hull is not None:
            self.drop_between_samples(local, centers, hull, ext)
        if self.region.checks_domain:
            _drop_posts_leaving(self.region, off + k[:, None, :], ext)
        self.stats.add(off, ext)

    def drop_between_samples(self, local, centers, hull, ext) -> None:
        """Empty the live pairs whose reach set over [0, tau] fails (hull first, then pieces)."""
        cell, j = np.nonzero(ext[:, :, 0] > 0)
        if cell.size == 0:
            return
        low, high = hull[0][cell, j], hull[1][cell, j]
        failed = np.flatnonzero(~self.region.boxes_ok(low, high))
        if failed.size == 0:
            return
        cell, j = cell[failed], j[failed]
        if self.table is not None:
            ok = self.table.pieces_pass(local[cell], j, centers[cell], self.region.boxes_ok)
        else:
            ok = pieces_pass(self.f, centers[cell], self.inputs[j], self.options.tau,
                             self.options.substeps, self.interval, j, self.z,
                             self.region.boxes_ok)
        ext[cell[~ok], j[~ok]] = 0


def _drop_posts_leaving(region: DomainRegion, lo, ext) -> None:
    """Empty the posts that meet a cell outside the domain (Algorithm 4, line 6)."""
    n = region.grid.dim
    flat_ext = ext.reshape(-1, n)
    live = np.flatnonzero(flat_ext[:, 0] > 0)
    if live.size == 0:
        return
    outside = region.leaving(lo.reshape(-1, n)[live], flat_ext[live])
    flat_ext[live[outside]] = 0
