"""A plant's vector field with its compiled kernel: the generic path of Algorithm 4 in numba.

``CompiledField(plant)`` is what ``abstract_plant`` hands to
``compute_abstraction``: called as f(X, U) it is ``plant.f_batch`` (the numpy
path, unchanged), and it carries the numba kernel compiled from the plant's
Expressions (``kernel_source``, ``kernel_template``), which computes successor
and post box per (cell, input) without assuming translation invariance,
parallel over cells (``numba.prange``; the thread count is numba's,
``NUMBA_NUM_THREADS``, by default the machine's cores).

Compilation: the kernel module is written once per plant (named by a hash of
its text) into the kernel directory -- ``$DGC_KERNEL_DIR``, else
``$XDG_CACHE_HOME/drake-guaranteed-control/kernels`` (default
``~/.cache/...``) -- and numba caches the machine code beside it
(``cache=True``), so the compile cost (seconds) is paid once per plant and
machine, not per run; :meth:`CompiledField.prepare` pays it and reports it.
The object pickles as its plant, so a worker process or a Dask worker
rebuilds it (and finds the kernel in its own cache).

Agreement with the numpy path: ties (see ``kernel_template``) are recomputed
with ``plant.f_batch`` by the numpy recipe, so both paths give the same
transitions pair for pair; ``TIE_CELLS`` is far above the difference of the
two successors (a few ulps of the state) and far below the measurement error
z = eta / 1e10 that SCOTS adds (tests/abcd/kernels/test_compiled_field.py).
"""

from __future__ import annotations

import logging
import time

import numba
import numpy as np

from systems.abcd.grid import UniformGrid
from systems.abcd.kernels.kernel_source import input_terms_source, kernel_module_source
from systems.abcd.kernels.numba_threads import PARALLEL_LOCK
from systems.abcd.kernels.tally_kernel import tally
from systems.errors import ParameterError
from systems.jit_modules import load_module, text_key
from systems.plants.compiled import NUMPY_NAMESPACE, compile_source
from systems.plants.plant import Plant
from systems.validation import instance_of

_log = logging.getLogger(__name__)

TIE_CELLS = 1e-11
"""Index arguments within this many cells (plus 64 ulps of their size) of an integer are
recomputed by numpy (ties). The kernel's successors differ from numpy's by a few ulps of the
state, orders of magnitude below; SCOTS's measurement error z = eta / 1e10 puts structured
near-ties 2e-10 cells from an integer (2 z / eta), 20 times above."""


TIE, TOO_FAR = 2, 3
"""Flags the kernel sets on a pair (``kernel_template.posts``)."""

PARALLEL_CHUNK_CELLS = 16
"""Cells a numba thread takes at a time: dynamic scheduling, so a thread that gets less of a
shared machine does less of the work."""


class CompiledField:
    """f(X, U) = ``plant.f_batch`` together with the plant's compiled abstraction kernel.

    Parameters
    ----------
    plant : Plant
    """

    def __init__(self, plant):
        self.plant = instance_of(plant, "CompiledField: plant", Plant)
        self.source = kernel_module_source(plant)
        self.key = text_key(self.source)
        terms_source, self.num_terms = input_terms_source(plant)
        self._input_terms = compile_source(terms_source, "input_terms", NUMPY_NAMESPACE)
        self.compile_seconds = None

    def __call__(self, X, U) -> np.ndarray:
        return self.plant.f_batch(X, U)

    def __reduce__(self):
        return (CompiledField, (self.plant,))

    def __repr__(self) -> str:
        return f"CompiledField({self.plant.name}, key {self.key})"

    @property
    def module(self):
        return load_module("abcd_kernel", self.key, self.source)

    def input_terms(self, inputs: np.ndarray) -> np.ndarray:
        """The hoisted input-only subexpressions per input: (M, K >= 1), numpy-evaluated."""
        inputs = np.atleast_2d(np.asarray(inputs, dtype=float))
        M = inputs.shape[0]
        if self.num_terms == 0:
            return np.zeros((M, 1))
        values = self._input_terms(None, inputs.T, None)
        out = np.empty((M, len(values)))
        for k, value in enumerate(values):
            out[:, k] = value
        return out

    def prepare(self) -> float:
        """Load (and on first use compile) the kernel; seconds spent, also kept in
        ``compile_seconds`` (0 if it was loaded before in this process)."""
        if self.compile_seconds is not None:
            return 0.0
        start = time.perf_counter()
        n, m = self.plant.n, max(self.plant.m, 1)
        grid = UniformGrid(np.zeros(n), np.ones(n), np.full(n, 3), (False,) * n)
        inputs = np.zeros((1, m))
        run_posts(self, grid, np.ones((1, n), dtype=np.int64), np.zeros(1, dtype=bool), inputs,
                  np.ones((1, n)), 0.1, 1)
        with PARALLEL_LOCK:
            tally(np.zeros((1, n), dtype=np.int16),
                               np.ones((1, n), dtype=np.uint16), np.zeros(n, dtype=np.int64),
                               np.zeros(n, dtype=np.int64))
        self.successors(np.zeros((1, n)), np.zeros(1, dtype=np.int64), inputs, 0.1, 1)
        self.compile_seconds = time.perf_counter() - start
        _log.info("kernel %s for %s ready in %.2f s", self.key, self.plant.name,
                  self.compile_seconds)
        return self.compile_seconds

    def successors(self, points, which, inputs, tau: float, substeps: int) -> np.ndarray:
        """x(tau) by the kernel's RK4 from points (P, n) under inputs[which] (tests, checks)."""
        points = np.ascontiguousarray(points, dtype=float)
        inputs = np.ascontiguousarray(np.atleast_2d(inputs), dtype=float)
        out = np.empty_like(points)
        self.module.successors(points, np.asarray(which, dtype=np.int64), inputs,
                               self.input_terms(inputs), float(tau) / int(substeps),
                               int(substeps), out)
        return out


def run_posts(field: CompiledField, grid: UniformGrid, multi: np.ndarray, skip: np.ndarray,
              inputs: np.ndarray, spread: np.ndarray, tau: float, substeps: int,
              offset: np.ndarray | None = None, extent: np.ndarray | None = None):
    """The kernel over cells ``multi`` (C, n) x every input, written into ``offset``
    (C*M, n) int16 and ``extent`` (C*M, n) uint16 (allocated if not given); returns the
    tie rows (T,), left empty for the caller to recompute.

    Raises ParameterError if a post lies more than 32767 cells from its source.
    """
    C, n = multi.shape
    M = inputs.shape[0]
    if offset is None:
        offset = np.empty((C * M, n), dtype=np.int16)
        extent = np.empty((C * M, n), dtype=np.uint16)
    flags = np.empty(C * M, dtype=np.uint8)
    with PARALLEL_LOCK, numba.parallel_chunksize(PARALLEL_CHUNK_CELLS):
        field.module.posts(
            np.ascontiguousarray(multi, dtype=np.int64), np.ascontiguousarray(skip, dtype=bool),
            np.ascontiguousarray(inputs, dtype=float), field.input_terms(inputs),
            np.ascontiguousarray(spread, dtype=float), grid.origin, grid.eta,
            np.ascontiguousarray(grid.last, dtype=float), grid.counts,
            np.array(grid.periodic, dtype=bool), float(tau) / int(substeps), int(substeps),
            TIE_CELLS, offset, extent, flags)
    if np.any(flags == TOO_FAR):
        raise ParameterError("compute_abstraction: a post lies more than 32767 cells from its "
                             "source; coarsen eta or shorten tau")
    return np.flatnonzero(flags == TIE)
