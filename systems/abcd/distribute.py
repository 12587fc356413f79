"""Chunks of Algorithm 4 on any ``concurrent.futures.Executor``.

Each chunk of domain cells is one pure call ``compute_posts(task)`` (see
``abstraction_chunk``): a ``ProcessPoolExecutor``, a ``ThreadPoolExecutor`` or a Dask
distributed ``Client``'s executor (``client.get_executor()``) can run it;
nothing here knows which. The calling process keeps the abstraction's
arrays and applies each returned chunk (``ChunkWork.fill``: avoid set,
between samples, domain) as it arrives, in any order: every (cell, input)
pair is computed independently and the totals are sums and extrema, so the
result is the in-process one, bit for bit.

At most ``in_flight`` chunks are submitted and not yet applied, which
bounds the memory the returned posts can hold (``memory`` counts them). A
chunk that raises cancels the chunks not yet started and re-raises.
"""

from __future__ import annotations

from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait

import numpy as np

from systems.abcd.abstraction_chunk import ChunkWork, compute_posts
from systems.progress import ProgressCallback

IN_FLIGHT = 8
"""Chunks submitted to an executor and not yet applied, at most."""


def fill_on_executor(executor: Executor, work: ChunkWork, chunks: list[np.ndarray],
                     progress: ProgressCallback | None = None,
                     in_flight: int = IN_FLIGHT) -> None:
    """Compute the posts of every chunk of local cells on ``executor`` and apply them."""
    total = int(sum(c.size for c in chunks))
    pending: dict[Future, np.ndarray] = {}
    waiting = list(reversed(chunks))
    done_cells = 0
    try:
        while waiting or pending:
            while waiting and len(pending) < in_flight:
                local = waiting.pop()
                pending[executor.submit(compute_posts, work.task(local))] = local
            finished, _ = wait(list(pending), return_when=FIRST_COMPLETED)
            for future in finished:
                local = pending.pop(future)
                work.fill(local, future.result())
                done_cells += local.size
                if progress is not None:
                    progress("abstraction", done_cells, total)
    finally:
        for future in pending:
            future.cancel()
