"""Memory estimates of the abstraction and the synthesis, checked before anything big is allocated.

Every array whose size grows with the number of cells D, of (cell, input)
pairs D M, or of cells in the domain's bounding window is counted here, with
the dtype it is allocated in; the caller compares the total with the limit
(:func:`memory_limit`) and raises :class:`~systems.errors.MemoryLimitError`
*before* the first such allocation. The estimates are upper bounds of the
peak of the numpy allocations (the tests compare them with ``tracemalloc``
measurements in 1 to 5 dimensions); the interpreter itself, with Drake and
numba loaded, is not included.

The default limit is 80 % of ``MemAvailable`` (Linux), and never more than
what the process's address-space limit (``ulimit -v``) leaves.
"""

from __future__ import annotations

import os
import resource

import numpy as np

from systems.abcd.boxcount import table_bytes
from systems.errors import MemoryLimitError
from systems.validation import positive_integer

BYTES_PER_PAIR_PER_DIM = 4
"""Stored relation: int16 lower-corner offset + uint16 extent, per dimension, per (cell, input)."""

DEFAULT_FRACTION = 0.8
"""Share of the available memory a computation may plan to use."""

_CHUNK_FLOATS_PER_PAIR_DIM = 16
"""float64 temporaries of one abstraction chunk per pair and dimension (RK4 stages, post bounds)."""

_CHUNK_INTS_PER_PAIR_DIM = 4
"""int64 temporaries of one chunk per pair and dimension (post corners and extents)."""

_INTER_SAMPLE_FLOATS_PER_PAIR_DIM = 10
"""Extra float64 temporaries of the between-samples hull per pair and dimension."""

_SYNTHESIS_INTS_PER_PAIR = 8
"""int64 temporaries per (cell, input) pair of one synthesis chunk besides the n extent steps
(lower corner, its temporary, far corner, corner index, gathered counts, total, ...)."""


def available_memory_bytes() -> int:
    """MemAvailable from /proc/meminfo (Linux), else physical memory."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return int(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))


def _address_space_left() -> int | None:
    """What ``ulimit -v`` still allows this process to map, or None without a limit."""
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY:
        return None
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmSize:"):
                    return max(0, int(soft) - int(line.split()[1]) * 1024)
    except OSError:
        pass
    return int(soft)


def memory_limit(limit_bytes: int | None) -> int:
    """The limit in bytes: ``limit_bytes`` if given, else the default of the module docstring."""
    if limit_bytes is not None:
        return positive_integer(limit_bytes, "memory_limit_bytes")
    limit = int(DEFAULT_FRACTION * available_memory_bytes())
    left = _address_space_left()
    return limit if left is None else min(limit, int(DEFAULT_FRACTION * left))


_BINARY_UNITS = ("KiB", "MiB", "GiB", "TiB", "PiB", "EiB")


def format_bytes(size: int | float) -> str:
    """``size`` bytes for a message: "512 bytes" below 1000, else 3 significant figures in
    the binary unit that keeps the number below 1000 ("1.50 KiB", "118 MiB", "2.00 GiB")."""
    value = float(size)
    if not np.isfinite(value):
        return f"{value} bytes"
    unit = "bytes"
    for larger in _BINARY_UNITS:
        if abs(value) < 999.5:  # 3 figures would not round it up to 1000
            break
        value, unit = value / 1024.0, larger
    if unit == "bytes":
        return "1 byte" if value == 1 else f"{value:.0f} bytes"
    return f"{value:#.3g}".rstrip(".") + f" {unit}"


def refuse_if_over(need: int, limit: int, what: str, fix: str) -> None:
    """Raise MemoryLimitError naming ``what`` and the sizes (``format_bytes``) if ``need``
    exceeds ``limit``."""
    if need > limit:
        raise MemoryLimitError(
            f"{what} needs about {format_bytes(need)}, more than the limit "
            f"{format_bytes(limit)}; {fix}", required_bytes=need, limit_bytes=limit)


def abstraction_bytes(cells: int, inputs: int, dim: int, window_cells: int, *,
                      index_itemsize: int, domain_table: bool, avoid_table: bool,
                      chunk_pairs: int, inter_sample: bool, classes: int, periodic,
                      window_counts, substeps: int, in_flight: int = 0) -> int:
    """Peak bytes of ``compute_abstraction`` (stored relation + masks + tables + one chunk).

    Parameters
    ----------
    cells, inputs, dim : int
        D, M, n.
    window_cells : int
        Cells of the domain's bounding window (the summed-area tables span it).
    index_itemsize : int
        Bytes of a stored flat index (``UniformGrid.index_dtype``).
    domain_table, avoid_table : bool
        Whether a table of the cells outside the domain / of the avoid cells is built.
    classes : int
        Representatives integrated by the translation-invariance shortcut (0 if unused).
    in_flight : int
        Chunks an executor may hold computed and not yet applied (0 in process):
        each holds its posts (and hulls) twice, as arrays and as their pickle.
    """
    pairs = int(cells) * int(inputs)
    stored = pairs * dim * BYTES_PER_PAIR_PER_DIM + cells * (index_itemsize + 1)
    window = window_cells * 2  # the domain and avoid masks over the window
    tables = 0
    pad = np.where(np.asarray(periodic, dtype=bool), np.asarray(window_counts), 0)
    one_table = table_bytes(window_counts, periodic, pad)
    tables += one_table * (int(domain_table) + int(avoid_table))
    chunk = min(pairs, int(chunk_pairs))
    per_pair = dim * (8 * _CHUNK_FLOATS_PER_PAIR_DIM + 8 * _CHUNK_INTS_PER_PAIR_DIM) + 64
    if inter_sample:
        per_pair += dim * 8 * _INTER_SAMPLE_FLOATS_PER_PAIR_DIM
    temporaries = chunk * per_pair + cells * dim * 8 * 2  # + multi-indices of a chunk's cells
    shortcut = classes * inputs * dim * 8 * (6 + (2 * substeps if inter_sample else 0))
    returned = in_flight * chunk * dim * 2 * (BYTES_PER_PAIR_PER_DIM + (16 if inter_sample else 0))
    return int(stored + window + tables + temporaries + shortcut + returned)


def synthesis_bytes(cells: int, inputs: int, dim: int, window_counts, periodic, *,
                    chunk_pairs: int, safety: bool, compiled: bool = False) -> int:
    """Peak bytes of one synthesis (reach, safety, or both for reach-and-stay).

    Per cell: value, input, flags and the source multi-index; per pair: the
    usable flags (and the allowed inputs of a safety game); per window cell:
    the current set and the local-index map. The numpy fixed point adds a
    summed-area table over the window and, per chunk of candidate pairs, the
    gathered post boxes and corner indices; the compiled one
    (``compiled_game``) a witness and a watch-list link per pair, and a stamp,
    candidate slots and a watch-list head per cell.
    """
    pairs = int(cells) * int(inputs)
    window_cells = int(np.prod(np.asarray(window_counts, dtype=float)))
    per_cell = 4 + 4 + 4 + dim * 8 + 8 * 3  # value, input, flags, source, candidates
    per_pair = 3 + (2 if safety else 1)  # valid, usable (+ its mask); allowed / winners
    if compiled:
        per_cell += 8 * 5  # stamp, candidate buffer, watch-list head, best input, winners
        per_pair += 0 if safety else 16  # witness + watch-list link (4 + 4, 8 + 8 at most)
        return int(cells * per_cell + pairs * per_pair + window_cells * (1 + 8))
    pad = np.where(np.asarray(periodic, dtype=bool), np.asarray(window_counts), 0)
    per_window = 1 + 8 + 3  # member, local index, dilation copies
    table = table_bytes(window_counts, periodic, pad)
    chunk = min(pairs, int(chunk_pairs)) * (dim * 4 + 8 * dim + 8 * _SYNTHESIS_INTS_PER_PAIR)
    return int(cells * per_cell + pairs * per_pair + window_cells * per_window + table + chunk)
