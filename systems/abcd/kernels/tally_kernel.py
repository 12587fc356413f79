"""Compiled passes over the stored relation (numba; the same for every plant).

``tally`` closes a chunk of Algorithm 4: it empties the offsets of empty
posts, counts the transitions sum over pairs of prod_i extent_i and widens
the bounds of the live posts' offsets -- one pass instead of numpy's
several temporaries of the chunk's size.
"""

import numpy as np
from numba import njit, prange

_BLOCK = 1 << 14
"""Rows per parallel block of ``tally``."""


@njit(parallel=True, cache=True)
def tally(offset, extent, low, high):
    """Zero the offsets of empty rows of (P, n) ``offset``/``extent``; return the transitions.

    ``low``/``high`` (n,) int64 receive min(offset) and max(offset + extent - 1) over the
    live rows (each entry only lowered / raised).
    """
    P, n = extent.shape
    blocks = (P + _BLOCK - 1) // _BLOCK
    counts = np.zeros(blocks, dtype=np.int64)
    lows = np.empty((blocks, n), dtype=np.int64)
    highs = np.empty((blocks, n), dtype=np.int64)
    for b in prange(blocks):
        for i in range(n):
            lows[b, i] = low[i]
            highs[b, i] = high[i]
        total = 0
        for r in range(b * _BLOCK, min(P, (b + 1) * _BLOCK)):
            if extent[r, 0] == 0:
                for i in range(n):
                    offset[r, i] = 0
                continue
            cells = 1
            for i in range(n):
                o = np.int64(offset[r, i])
                e = np.int64(extent[r, i])
                cells *= e
                lows[b, i] = min(lows[b, i], o)
                highs[b, i] = max(highs[b, i], o + e - 1)
            total += cells
        counts[b] = total
    for b in range(blocks):
        for i in range(n):
            low[i] = min(low[i], lows[b, i])
            high[i] = max(high[i], highs[b, i])
    return counts.sum()
