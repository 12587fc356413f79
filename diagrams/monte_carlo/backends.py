"""Which backend runs a Monte-Carlo batch: the supervised local pool, a Dask cluster, any executor.

``run_monte_carlo`` (runner.py) hands its batch here:

- no executor: the supervised process pool (pool_backend.py);
- a :class:`~systems.executors.DaskExecutor`: supervised chunks on the
  cluster (dask_backend.py; it imports the optional ``distributed`` only then);
- any other ``concurrent.futures.Executor``: executor_backend.py.

The factory and judge are checked to pickle wherever the backend needs it,
with the pickler that backend uses, before any work starts.
"""

from __future__ import annotations

import uuid
from concurrent.futures import Executor, ProcessPoolExecutor

from diagrams.monte_carlo.batch import Batch, check_picklable
from diagrams.monte_carlo.dask_backend import run_on_dask
from diagrams.monte_carlo.executor_backend import run_on_executor
from diagrams.monte_carlo.pool_backend import SupervisedPool
from diagrams.monte_carlo.session import SimulationSession, remember_session
from systems.executors import DaskExecutor


def run_batch(executor: Executor | None, batch: Batch, ranges: list[tuple[int, int]],
              workers: int, session: SimulationSession, on_chunk) -> None:
    """Run every range of ``batch`` on the backend ``executor`` selects; every sample ends in
    ``on_chunk``, as a result or an error record."""
    factory, judge = batch.factory, batch.judge
    if executor is None:  # SupervisedPool checks that the batch pickles, pickling it once
        SupervisedPool(batch, workers, on_chunk).run(ranges)
    elif isinstance(executor, DaskExecutor):
        run_on_dask(executor, batch, ranges, on_chunk)
    else:
        key = uuid.uuid4().hex
        remember_session(key, session)  # an in-process executor reuses the built loop
        if isinstance(executor, ProcessPoolExecutor):
            check_picklable(factory, judge, "a ProcessPoolExecutor")
        run_on_executor(executor, batch, ranges, key, on_chunk)
