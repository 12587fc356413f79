"""Which engine runs a Monte-Carlo batch: the supervised local pool, a Dask cluster, any executor.

``run_monte_carlo`` (diagrams/monte_carlo.py) hands its batch here:

- no executor: the supervised process pool (diagrams/process_pool.py);
- a :class:`~systems.executors.DaskExecutor`: supervised chunks on the
  cluster (diagrams/dask_runs.py; it imports ``distributed`` only then);
- any other ``concurrent.futures.Executor``: diagrams/executors.py.

The factory and judge are checked to pickle wherever the engine needs it,
with the pickler that engine uses, before any work starts.
"""

from __future__ import annotations

import pickle
import uuid
from concurrent.futures import Executor, ProcessPoolExecutor

from diagrams.executors import run_on_executor
from diagrams.pool_worker import Batch
from diagrams.process_pool import SupervisedPool
from diagrams.simulation_session import SimulationSession, describe, remember_session
from systems.errors import ParameterError
from systems.executors import DaskExecutor


def run_batch(executor: Executor | None, batch: Batch, ranges: list[tuple[int, int]],
              workers: int, session: SimulationSession, on_chunk) -> None:
    """Run every range of ``batch`` on the engine ``executor`` selects; every sample ends in
    ``on_chunk``, as a result or an error record."""
    factory, judge, options = batch.factory, batch.judge, batch.options
    if executor is None:
        if options.start_method != "fork":
            _check_picklable(factory, judge, f"start_method {options.start_method!r}")
        SupervisedPool(batch, workers, on_chunk).run(ranges)
    elif isinstance(executor, DaskExecutor):
        from distributed.protocol.pickle import dumps  # pickle, else cloudpickle

        from diagrams.dask_runs import run_on_dask  # imports distributed: only when used

        _check_picklable(factory, judge, "a Dask cluster", dumps,
                         "use classes and functions that the workers can import")
        run_on_dask(executor, batch, ranges, on_chunk)
    else:
        key = uuid.uuid4().hex
        remember_session(key, session)  # an in-process executor reuses the built loop
        if isinstance(executor, ProcessPoolExecutor):
            _check_picklable(factory, judge, "a ProcessPoolExecutor")
        run_on_executor(executor, batch, ranges, key, on_chunk)


def _check_picklable(factory, judge, why: str, dumps=pickle.dumps,
                     fix: str = "use module-level classes and functions, or start_method "
                     "'fork'") -> None:
    for what, thing in (("factory", factory), ("judge", judge)):
        try:
            dumps(thing)
        except Exception as error:
            raise ParameterError(
                f"run_monte_carlo: the {what} {describe(thing)} cannot be pickled ({error}), "
                f"which {why} needs; {fix}") from None
