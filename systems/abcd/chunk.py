"""One chunk of Algorithm 4: post boxes, the avoid set, between samples, the domain.

``ChunkWork.fill`` runs lines 2-9 of Algorithm 4 for a block of domain cells
and every input, writing the offsets and extents of their posts into the
abstraction's arrays. ``ChunkWork.posts`` is the single per-(cell, input)
computation of the post boxes (a compiled kernel can replace it); the avoid
sources, the between-samples check and the posts leaving the domain are
applied to its output.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from systems.abcd.between_samples import hulls_and_displacements, pieces_pass
from systems.abcd.grid import UniformGrid
from systems.abcd.posts import exact_post_boxes, store_exact, table_posts
from systems.abcd.region import DomainRegion
from systems.abcd.successor import BatchVectorField, successor_displacements


class Stats:
    """Running totals of a computation: transitions and the post offset bounds."""

    def __init__(self, n: int):
        self.transitions = 0
        self.offset_min = np.zeros(n, dtype=np.int64)
        self.offset_max = np.zeros(n, dtype=np.int64)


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

    def fill(self, local: np.ndarray) -> None:
        """Lines 2-9 of Algorithm 4 for the domain cells ``local`` and every input."""
        grid, M, n = self.grid, self.inputs.shape[0], self.grid.dim
        k = grid.flat_to_multi(self.domain_cells[local])
        centers = grid.origin + k * grid.eta
        rows = slice(local[0] * M, (local[-1] + 1) * M)
        off = self.offset[rows].reshape(local.size, M, n)
        ext = self.extent[rows].reshape(local.size, M, n)
        hull = self.posts(local, k, centers, off, ext)
        ext[self.avoid_of_domain[local]] = 0
        if hull is not None:
            self.drop_between_samples(local, centers, hull, ext)
        if self.region.checks_domain:
            _drop_posts_leaving(self.region, off + k[:, None, :], ext)
        off[ext[:, :, 0] == 0] = 0
        self.stats.transitions += int(np.prod(ext, axis=2, dtype=np.int64).sum())

    def posts(self, local, k, centers, off, ext):
        """The post boxes of a chunk (the one per-(cell, input) computation), and the hulls.

        Writes offsets and extents into ``off``, ``ext`` (C, M, n); returns
        the between-samples hulls (lower, upper) (C, M, n) or None.
        """
        if self.table is not None:
            table_posts(self.table, self.grid, local, k, centers, self.spread, off, ext,
                        self.stats, self.f, self.inputs, self.options)
            return self.table.hulls(local, centers)
        hull = None
        if self.interval is not None:
            low, high, displacement = hulls_and_displacements(
                self.f, centers, self.inputs, self.options.tau, self.options.substeps,
                self.interval, self.z, self.options.chunk_pairs)
            hull = (low, high)
        else:
            displacement = successor_displacements(
                self.f, centers, self.inputs, self.options.tau, self.options.substeps,
                self.options.chunk_pairs)
        lo, e = exact_post_boxes(self.grid, centers, displacement, self.spread)
        store_exact(off, ext, lo - k[:, None, :], e, self.stats)
        return hull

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
