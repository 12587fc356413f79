r"""Compiled steps of the fixed-point games (``synthesis``), in numba.

The games ask, for a (cell x, input u), "is the post box F2(x, u) inside the
current set Y?". ``numpy_game`` answers with summed-area tables rebuilt at
every step; here a post box is scanned cell by cell against Y (a byte per
window cell), stopping at the first cell outside.

Reachability (``first_witnesses``, ``link_watchers``, ``reach_level``) grows
Y, so a post cell found outside Y stays a *witness* until it joins Y. Each
pair keeps the position of its witness in its box (the box coordinates
packed into one unsigned integer, ``packing``) and *watches* that cell: the
pairs watching a cell form a linked list (a head per cell, a link per pair;
the two-watched-literal scheme of SAT solvers with one watch). When the cells
of level i - 1 join Y, only the pairs watching them scan on, from their
witness (the cells before it in the box were inside Y then, and still are):
to the next outside cell, which they watch next, or to the end of the box,
which wins their source cell at level i (the lowest-ranked such input is
kept). Over the whole game a pair's box is scanned about once -- the work of
SCOTS's predecessor counters, O(transitions), without storing predecessor
lists (4 bytes per transition there; 8 bytes per pair here).

Safety (``gather``, ``safe_step``) shrinks Y, so a pair once refused stays
refused; the candidates of a step are the cells whose posts can meet the
cells just removed, x in y + [-after, before] per dimension (``after`` the
largest upper post offset, ``before`` minus the smallest lower one), found by
enumerating that box around each removed cell y, deduplicated with a stamp
per cell, and their allowed pairs are scanned again from the box's first
cell, in parallel over candidates.

Boxes are in the coordinates of the domain's window (``compiled_game``);
periodic dimensions wrap. The loops are written out in full rather than as
helper calls: numba counts the references of every array passed to a call,
which here cost several times the work of the call.
"""

import numpy as np
from numba import njit, prange

INSIDE, NEVER = -1, -2
"""Besides a cell: the post is inside Y; it can never be (a cell outside the domain)."""


@njit(cache=True)
def gather(changed, source, counts, strides, periodic, before, after, local_of_flat, excluded,
           stamp, mark, out):
    """Cells not ``excluded`` whose posts can meet a ``changed`` cell, written to ``out``.

    Returns their number. ``stamp[x] == mark`` dedupes (the caller gives a new mark each step).
    """
    n = counts.size
    low = np.empty(n, dtype=np.int64)
    size = np.empty(n, dtype=np.int64)
    pos = np.zeros(n, dtype=np.int64)
    found = 0
    for t in range(changed.size):
        y = changed[t]
        volume = 1
        flat = 0
        for i in range(n):
            lo = source[y, i] - after[i]
            hi = source[y, i] + before[i]
            if periodic[i]:
                if hi - lo + 1 >= counts[i]:
                    lo, size[i] = 0, counts[i]
                else:
                    size[i] = hi - lo + 1
                    lo %= counts[i]
            else:
                lo, hi = max(lo, 0), min(hi, counts[i] - 1)
                size[i] = hi - lo + 1
            low[i] = lo
            volume *= size[i]
            pos[i] = 0
            flat += lo * strides[i]
        for _ in range(volume):
            x = local_of_flat[flat]
            if x >= 0 and not excluded[x] and stamp[x] != mark:
                stamp[x] = mark
                out[found] = x
                found += 1
            i = 0
            while i < n:  # odometer, dimension 0 fastest, the window index carried along
                pos[i] += 1
                flat += strides[i]
                if periodic[i] and low[i] + pos[i] == counts[i]:
                    flat -= counts[i] * strides[i]
                if pos[i] < size[i]:
                    break
                flat -= pos[i] * strides[i]
                if periodic[i] and low[i] + pos[i] >= counts[i]:
                    flat += counts[i] * strides[i]
                pos[i] = 0
                i += 1
    return found


@njit(parallel=True, cache=True)
def safe_step(candidates, count, M, source, offset, extent, allowed, member, counts, strides,
              periodic, keeps):
    """Refuse the allowed inputs of each candidate whose post left Y (in place, parallel over
    candidates); keeps[t] = 1 if an allowed input remains, else 0."""
    n = counts.size
    for t in prange(count):
        low = np.empty(n, dtype=np.int64)
        pos = np.zeros(n, dtype=np.int64)
        x = candidates[t]
        keeps[t] = 0
        for j in range(M):
            row = x * M + j
            if not allowed[row]:
                continue
            flat = 0
            inside = True
            for i in range(n):
                lo = source[x, i] + np.int64(offset[row, i])
                if periodic[i]:
                    lo %= counts[i]
                elif lo < 0 or lo + np.int64(extent[row, i]) > counts[i]:
                    inside = False
                low[i] = lo
                pos[i] = 0
                flat += lo * strides[i]
            while inside:
                if member[flat] == 0:
                    inside = False
                    break
                i = 0
                while i < n:  # odometer, dimension 0 fastest, the window index carried along
                    pos[i] += 1
                    flat += strides[i]
                    if periodic[i] and low[i] + pos[i] == counts[i]:
                        flat -= counts[i] * strides[i]
                    if pos[i] < np.int64(extent[row, i]):
                        break
                    flat -= pos[i] * strides[i]
                    if periodic[i] and low[i] + pos[i] >= counts[i]:
                        flat += counts[i] * strides[i]
                    pos[i] = 0
                    i += 1
                if i == n:
                    break
            if inside:
                keeps[t] = 1
            else:
                allowed[row] = False


# The scan of a post box against Y, written out in first_witnesses and reach_level alike
# (a call per pair, even inlined by numba, cost three times the scan):
#   lo_i = source + offset (wrapped where periodic; NEVER if outside the window), the box
#   position pos from the packed witness, the window index carried along an odometer
#   (dimension 0 fastest), stopping at the first cell with member == 0: its local cell
#   (NEVER if it is not a domain cell) and packed position; INSIDE if there is none.


@njit(parallel=True, cache=True)
def first_witnesses(M, source, offset, extent, usable, member, counts, strides, periodic,
                    shifts, masks, local_of_flat, excluded, witness, watched):
    """Each usable pair of a cell not ``excluded``: the first post cell outside Y.

    ``watched[row]`` = its local cell (its packed box position in ``witness[row]``), INSIDE
    if the post is inside Y, NEVER if it can never be (or the pair is not played).
    """
    n = counts.size
    for x in prange(source.shape[0]):
        low = np.empty(n, dtype=np.int64)
        pos = np.empty(n, dtype=np.int64)
        for j in range(M):
            row = x * M + j
            watched[row] = NEVER
            if excluded[x] or not usable[row]:
                continue
            cell, flat = INSIDE, 0
            for i in range(n):
                lo = source[x, i] + np.int64(offset[row, i])
                if periodic[i]:
                    lo %= counts[i]
                elif lo < 0 or lo + np.int64(extent[row, i]) > counts[i]:
                    cell = NEVER
                low[i] = lo
                pos[i] = 0
                flat += lo * strides[i]
            while cell == INSIDE:
                if member[flat] == 0:
                    cell = np.int64(local_of_flat[flat])
                    cell = NEVER if cell < 0 else cell
                    break
                i = 0
                while i < n:
                    pos[i] += 1
                    flat += strides[i]
                    if periodic[i] and low[i] + pos[i] == counts[i]:
                        flat -= counts[i] * strides[i]
                    if pos[i] < np.int64(extent[row, i]):
                        break
                    flat -= pos[i] * strides[i]
                    if periodic[i] and low[i] + pos[i] >= counts[i]:
                        flat += counts[i] * strides[i]
                    pos[i] = 0
                    i += 1
                if i == n:
                    break
            watched[row] = cell
            if cell >= 0:
                packed = 0
                for i in range(n):
                    packed |= pos[i] << shifts[i]
                witness[row] = packed


@njit(cache=True)
def link_watchers(M, watched, head, rank, stamp, best, touched):
    """Turn ``watched`` into the watch lists in place (``head[cell]`` -> row -> next row ...)
    and collect the cells some post of which is inside Y already (level 1, lowest rank
    kept). Returns their number (cells in ``touched``, inputs in ``best``).
    """
    found = 0
    for row in range(watched.size):
        cell = watched[row]
        if cell >= 0:
            watched[row] = head[cell]
            head[cell] = row
        elif cell == INSIDE:
            x, j = row // M, row % M
            if stamp[x] != 1:
                stamp[x] = 1
                best[x] = j
                touched[found] = x
                found += 1
            elif rank[j] < rank[best[x]]:
                best[x] = j
    return found


@njit(cache=True)
def reach_level(new, level, M, source, offset, extent, member, counts, strides, periodic,
                shifts, masks, local_of_flat, excluded, rank, witness, link, head, stamp, best,
                touched):
    """The pairs watching a cell that just joined Y scan on from their witness: an inside
    post offers its source cell at ``level`` (lowest rank kept), else the pair watches the
    next outside cell. Returns how many cells win (in ``touched``, inputs in ``best``)."""
    n = counts.size
    low = np.empty(n, dtype=np.int64)
    pos = np.empty(n, dtype=np.int64)
    found = 0
    for t in range(new.size):
        row = head[new[t]]
        head[new[t]] = -1
        while row >= 0:
            following = link[row]
            x = row // M
            if excluded[x]:
                row = following
                continue
            code = np.int64(witness[row])
            cell, flat = INSIDE, 0
            for i in range(n):
                lo = source[x, i] + np.int64(offset[row, i])
                if periodic[i]:
                    lo %= counts[i]
                low[i] = lo
                pos[i] = (code >> shifts[i]) & masks[i]
                k = lo + pos[i]
                if k >= counts[i]:
                    k -= counts[i]
                flat += k * strides[i]
            while True:
                if member[flat] == 0:
                    cell = np.int64(local_of_flat[flat])
                    cell = NEVER if cell < 0 else cell
                    break
                i = 0
                while i < n:
                    pos[i] += 1
                    flat += strides[i]
                    if periodic[i] and low[i] + pos[i] == counts[i]:
                        flat -= counts[i] * strides[i]
                    if pos[i] < np.int64(extent[row, i]):
                        break
                    flat -= pos[i] * strides[i]
                    if periodic[i] and low[i] + pos[i] >= counts[i]:
                        flat += counts[i] * strides[i]
                    pos[i] = 0
                    i += 1
                if i == n:
                    break
            if cell == INSIDE:
                j = row % M
                if stamp[x] != level:
                    stamp[x] = level
                    best[x] = j
                    touched[found] = x
                    found += 1
                elif rank[j] < rank[best[x]]:
                    best[x] = j
            elif cell >= 0:
                packed = 0
                for i in range(n):
                    packed |= pos[i] << shifts[i]
                witness[row] = packed
                link[row] = head[cell]
                head[cell] = row
            row = following
    return found


@njit(cache=True)
def set_members(cells, source, strides, member, value):
    """member[window index of each cell] = value."""
    n = strides.size
    for t in range(cells.size):
        flat = 0
        for i in range(n):
            flat += source[cells[t], i] * strides[i]
        member[flat] = value


def packing(max_extent) -> tuple[np.ndarray, np.ndarray, type]:
    """(shifts, masks, dtype) packing box coordinates 0..max_extent[i] - 1 into one integer.

    uint32 while the bits fit in 31, else uint64 (up to 62); the dtype's largest value
    marks a post that can never be inside. Raises ValueError beyond: such posts are too
    wide to scan.
    """
    bits = [max(1, int(e - 1).bit_length()) for e in np.asarray(max_extent, dtype=np.int64)]
    total = sum(bits)
    if total > 62:
        raise ValueError(f"post boxes of up to {list(max_extent)} cells need {total} bits")
    shifts = np.concatenate([[0], np.cumsum(bits[:-1])]).astype(np.int64)
    masks = np.array([(1 << b) - 1 for b in bits], dtype=np.int64)
    return shifts, masks, (np.uint32 if total <= 31 else np.uint64)
