"""Where parallel work runs: this machine's worker processes, this process, or a Dask cluster.

The Monte-Carlo runner (``run_monte_carlo(..., executor=...)``) and the
abstraction's chunks take any ``concurrent.futures.Executor``; this module
makes one from options, so that a study, the main job and a user's script
choose with one value:

- ``ExecutorOptions()`` (kind "local"): :func:`open_executor` yields ``None``,
  which every runner reads as "my own local backend" (the Monte-Carlo
  runner's supervised process pool of ``MonteCarloOptions.workers``);
- ``ExecutorOptions(kind="dask")``: a Dask ``distributed.LocalCluster`` of
  ``workers`` worker processes started here, and stopped (its processes
  killed) when the ``with`` block ends;
- ``ExecutorOptions(kind="dask", scheduler="tcp://host:8786")``: an existing
  Dask cluster; only the client is closed at the end.

:class:`InProcessExecutor` runs each call at once in the calling thread (for
debugging, profiling, and work that cannot be sent to another process).

    >>> with open_executor(ExecutorOptions(kind="dask", workers=2)) as executor:
    ...     result = run_monte_carlo(factory, judge, samples, options, executor=executor)

A Dask cluster is reached through :class:`DaskExecutor`, a ``Client`` wrapped
as an ``Executor``, which the Monte-Carlo runner recognizes to supervise its
chunks on the cluster (diagrams/monte_carlo/dask_backend.py). What is shipped to the workers
is pickled (cloudpickle): the closed-loop factory, the judge, the options and
each chunk's samples; each worker builds the closed loop itself, once per
batch, so the workers need this package and Drake installed, at the same
versions as the client.
"""

from __future__ import annotations

import logging
import os
import re
import socket
from collections.abc import Iterator
from concurrent.futures import Executor, Future
from contextlib import contextmanager
from dataclasses import dataclass

from systems.errors import ExecutorStartError, ParameterError, ParameterTypeError
from systems.validation import instance_of, one_of, positive_integer, positive_real

_log = logging.getLogger(__name__)

LOCAL = "local"
DASK = "dask"
EXECUTOR_KINDS = (LOCAL, DASK)

LOCAL_CLUSTER_ALLOWED_FAILURES = 0
"""Dask's ``distributed.scheduler.allowed-failures`` in a LocalCluster started here: a task
whose worker dies fails at once (KilledWorker) and the Monte-Carlo runner retries its samples
itself, each alone, as the local pool does; Dask's own default (3) would rerun a chunk that
kills its worker three more times first."""

LOCAL_CLUSTER_HTTP = "127.0.0.1:0"
"""Where a LocalCluster's scheduler serves HTTP (Dask always starts it): this machine only, on a
free port (the default 8787 warns when taken, e.g. by a second cluster)."""

REMOTE_SCHEMES = ("tcp", "tls", "ws", "wss")
"""The address schemes of a remote Dask scheduler (``tcp`` when none is given); ``tls`` and
``wss`` need Dask's TLS configuration (``distributed.comm.tls.*``). ``inproc`` is a scheduler
in this process, never a remote one; ``ucx`` needs the UCX package, not a dependency here."""

_ADDRESS = re.compile(r"^(?:(?P<scheme>[A-Za-z][A-Za-z0-9+.-]*)://)?"
                      r"(?P<host>\[[0-9A-Fa-f:.]+\]|[^\s/:\[\]]+):(?P<port>[0-9]{1,5})/?$")


@dataclass(frozen=True)
class ExecutorOptions:
    """Which backend runs the chunks of parallel work.

    Attributes
    ----------
    kind : str
        "local" (each runner's own process pool on this machine) or "dask".
    scheduler : str, optional
        Address of an existing Dask scheduler, e.g. "tcp://10.0.0.5:8786"
        (``dask scheduler`` prints it). None with kind "dask": a LocalCluster.
    workers : int, optional
        Worker processes of the LocalCluster (default: the CPU count). Not
        with ``scheduler``: an existing cluster has the workers it has.
    threads_per_worker : int
        Threads per LocalCluster worker process. 1 (the default) lets the
        runner's watchdog kill a worker stuck inside Drake without taking
        other runs with it.
    connect_timeout_s : float
        How long to try to reach the scheduler.
    worker_wait_s : float
        How long to wait for a first worker at the start; during a batch, how
        long the runner tolerates a cluster without any worker before it
        records the samples not yet run as errors instead of waiting for ever.
    """

    kind: str = LOCAL
    scheduler: str | None = None
    workers: int | None = None
    threads_per_worker: int = 1
    connect_timeout_s: float = 30.0
    worker_wait_s: float = 120.0

    def __post_init__(self):
        set_ = object.__setattr__
        one_of(self.kind, "ExecutorOptions.kind", EXECUTOR_KINDS)
        if self.scheduler is not None:
            if not isinstance(self.scheduler, str):
                raise ParameterTypeError(f"ExecutorOptions.scheduler must be an address string "
                                         f"like 'tcp://host:8786', got {self.scheduler!r}")
            check_scheduler_address(self.scheduler)
            if self.kind != DASK:
                raise ParameterError(f"ExecutorOptions.scheduler is {self.scheduler!r} but kind "
                                     f"is {self.kind!r}; a scheduler address needs kind 'dask'")
        if self.workers is not None:
            set_(self, "workers", positive_integer(self.workers, "ExecutorOptions.workers"))
            if self.scheduler is not None:
                raise ParameterError(f"ExecutorOptions.workers is {self.workers} with the "
                                     f"scheduler {self.scheduler!r}; the workers of an existing "
                                     "cluster are started with it (dask worker ADDRESS): drop "
                                     "workers")
        set_(self, "threads_per_worker", positive_integer(
            self.threads_per_worker, "ExecutorOptions.threads_per_worker"))
        set_(self, "connect_timeout_s", positive_real(self.connect_timeout_s,
                                                      "ExecutorOptions.connect_timeout_s"))
        set_(self, "worker_wait_s", positive_real(self.worker_wait_s,
                                                  "ExecutorOptions.worker_wait_s"))

    @property
    def local_workers(self) -> int:
        return self.workers if self.workers is not None else (os.cpu_count() or 1)

    def describe(self) -> str:
        """E.g. "local", "dask LocalCluster (2 workers x 1 thread)", "dask tcp://host:8786"."""
        if self.kind == LOCAL:
            return LOCAL
        if self.scheduler is not None:
            return f"dask {self.scheduler}"
        return f"dask LocalCluster ({self.local_workers} workers x {self.threads_per_worker} " \
               f"thread{'s' if self.threads_per_worker > 1 else ''})"


class InProcessExecutor(Executor):
    """Runs each submitted call at once, in the calling thread.

    For debugging and profiling, and for factories or judges that cannot be
    sent to another process. A run stuck inside one Drake integration step
    (e.g. a NaN derivative) cannot be stopped here, not even by Ctrl-C: the
    Monte-Carlo runner's default process pool can kill it.

    An ``Exception`` of the call is set on its future; a ``KeyboardInterrupt``
    (Ctrl-C) or ``SystemExit`` is not: it leaves ``submit`` at once, and the
    futures of the calls submitted before stay done with their results (the
    Monte-Carlo runner keeps them in its partial result).
    """

    def submit(self, fn, /, *args, **kwargs) -> Future:  # the Executor interface
        future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except Exception as error:
            future.set_exception(error)
        return future


class DaskExecutor(Executor):
    """A Dask ``distributed.Client`` as a ``concurrent.futures.Executor``.

    ``submit`` runs the call on the cluster (never cached: ``pure=False``).
    The Monte-Carlo runner recognizes this class and supervises its chunks
    (a watchdog on each worker, retries of lost samples, a stop flag on
    Ctrl-C: diagrams/monte_carlo/dask_backend.py); a bare ``client.get_executor()`` works
    too, with the guarantees of any executor (diagrams/monte_carlo/executor_backend.py).

    Parameters
    ----------
    client : distributed.Client
    worker_wait_s : float
        See :class:`ExecutorOptions`.
    cluster : distributed.LocalCluster, optional
        A cluster this executor owns: ``shutdown`` closes it (which kills its
        worker processes) after the client.
    description : str
    owns_client : bool, optional
        Whether ``shutdown`` closes the client; default: if it owns a cluster.
        A caller's own client stays open.
    """

    def __init__(self, client, worker_wait_s: float = ExecutorOptions.worker_wait_s,
                 cluster=None, description: str = "", owns_client: bool | None = None):
        self.client = client
        self.worker_wait_s = positive_real(worker_wait_s, "DaskExecutor worker_wait_s")
        self.description = description or f"dask {client.scheduler.address}"
        self._cluster = cluster
        self._owns_client = cluster is not None if owns_client is None else bool(owns_client)
        self._inner = client.get_executor(pure=False)

    def submit(self, fn, /, *args, **kwargs) -> Future:  # the Executor interface
        return self._inner.submit(fn, *args, **kwargs)

    def worker_count(self) -> int:
        """Workers connected to the scheduler now."""
        return len(self.client.nthreads())

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._inner.shutdown(wait=wait and not cancel_futures)
        if self._owns_client:
            self.client.close()
            self._owns_client = False
        if self._cluster is not None:
            self._cluster.close()  # kills the worker processes, also those stuck inside Drake
            self._cluster = None

    def __repr__(self) -> str:
        return f"DaskExecutor({self.description})"


def executor_kind(executor: Executor | None) -> str:
    """"dask" for a Dask executor, "local" for None (the runner's own pool) or any other."""
    if isinstance(executor, DaskExecutor) or type(executor).__module__.startswith("distributed"):
        return DASK
    return LOCAL


def scheduler_address(executor: Executor | None) -> str | None:
    """The scheduler address of a Dask executor (so a child process can join the same cluster).

    None for a local executor (None, a process or thread pool, ``InProcessExecutor``).
    """
    if isinstance(executor, DaskExecutor):
        return str(executor.client.scheduler.address)
    client = getattr(executor, "_client", None)
    if executor_kind(executor) == DASK and client is not None:
        return str(client.scheduler.address)
    return None


@contextmanager
def open_executor(options: ExecutorOptions) -> Iterator[Executor | None]:
    """The executor ``options`` choose (None for "local"), shut down when the block ends.

    Raises
    ------
    ExecutorStartError
        ``distributed`` is not installed, no scheduler answers at the address,
        or no worker joined within ``worker_wait_s``.
    """
    instance_of(options, "open_executor options", ExecutorOptions)
    if options.kind == LOCAL:
        yield None
        return
    executor = start_dask(options)
    try:
        yield executor
    finally:
        executor.shutdown(wait=False, cancel_futures=True)


def start_dask(options: ExecutorOptions) -> DaskExecutor:
    """A DaskExecutor on a new LocalCluster, or on the cluster at ``options.scheduler``."""
    try:
        import dask
        from distributed import Client, LocalCluster
    except ImportError as error:
        raise ExecutorStartError(
            f"ExecutorOptions.kind 'dask' needs the distributed package ({error}); install it "
            "with pip install 'drake-guaranteed-control[dask]'") from None
    if options.scheduler is None:
        return _local_cluster(options, Client, LocalCluster, dask.config)
    client = _connect(options, Client)
    try:
        client.wait_for_workers(1, timeout=options.worker_wait_s)
    except (OSError, TimeoutError):
        client.close()
        raise ExecutorStartError(
            f"the Dask cluster at {options.scheduler!r} has no worker after "
            f"{options.worker_wait_s:g} s (ExecutorOptions.worker_wait_s); start workers with "
            f"`dask worker {options.scheduler}` on machines with this package installed") \
            from None
    _log.info("connected to the Dask cluster at %s (%d workers)", options.scheduler,
              len(client.nthreads()))
    return DaskExecutor(client, options.worker_wait_s, None, options.describe(),
                        owns_client=True)


def check_scheduler_address(address: str) -> tuple[str, str, int]:
    """``(scheme, host, port)`` of a remote scheduler address such as ``tcp://host:8786``.

    The scheme is one of ``REMOTE_SCHEMES`` (``tcp`` when none is given), the host is not
    empty and the port lies in 1..65535. Raises ParameterError naming the address and the fix.
    """
    match = _ADDRESS.match(address)
    scheme = (match.group("scheme") or "tcp").lower() if match else ""
    if match is None or scheme not in REMOTE_SCHEMES or not 0 < int(match.group("port")) < 2**16:
        given = address.partition("://")[0] if "://" in address else ""
        why = (f"its scheme {given!r} is not one of a remote scheduler's "
               f"({', '.join(REMOTE_SCHEMES)})" if given and given.lower() not in REMOTE_SCHEMES
               else "it needs a host and a port in 1..65535")
        raise ParameterError(f"ExecutorOptions.scheduler {address!r} is not a scheduler "
                             f"address: {why}; give e.g. 'tcp://host:8786' (`dask scheduler` "
                             "prints it)")
    return scheme, match.group("host").strip("[]"), int(match.group("port"))


def _connect(options: ExecutorOptions, client_class):
    """A Client connected to ``options.scheduler``, or ExecutorStartError (one sentence).

    A plain socket first: a Client that fails to connect leaves its event-loop thread running
    in this process (a later fork would copy it) and its ``__del__`` waits twice the timeout
    for a scheduler that never answered; a Client whose constructor raised anyway is closed
    at once (:func:`_discard`)."""
    scheme, host, port = check_scheduler_address(options.scheduler)
    failure = (f"no Dask scheduler answered at ExecutorOptions.scheduler {options.scheduler!r} "
               f"within {options.connect_timeout_s:g} s")
    try:
        with socket.create_connection((host, port), timeout=options.connect_timeout_s):
            pass
    except OSError as error:
        raise ExecutorStartError(f"{failure} ({error.strerror or error}); start one with "
                                 "`dask scheduler` and give the address it prints") from None
    client = client_class.__new__(client_class)
    try:
        client.__init__(options.scheduler, timeout=options.connect_timeout_s,
                        set_as_default=False)
    except Exception as error:  # TypeError (no TLS context), ValueError, OSError, TimeoutError
        _discard(client)
        hint = (" (a TLS address needs Dask's TLS configuration, distributed.comm.tls.*)"
                if scheme in ("tls", "wss") else "")
        raise ExecutorStartError(f"{failure}: {type(error).__name__}: {error}{hint}; check the "
                                 "address `dask scheduler` printed") from None
    return client


def _discard(client) -> None:
    """Mark a half-made Client closed and stop its event-loop thread: nothing waits at exit."""
    client.status = "closed"
    runner = getattr(client, "_loop_runner", None)
    if runner is not None:
        try:
            runner.stop()
        except Exception:  # a loop that never started
            _log.debug("the half-made Dask client's loop did not stop cleanly", exc_info=True)


def _local_cluster(options: ExecutorOptions, client_class, cluster_class, config) -> DaskExecutor:
    try:
        with config.set({"distributed.scheduler.allowed-failures":
                         LOCAL_CLUSTER_ALLOWED_FAILURES}):
            cluster = cluster_class(n_workers=options.local_workers,
                                    threads_per_worker=options.threads_per_worker,
                                    processes=True, dashboard_address=LOCAL_CLUSTER_HTTP)
    except Exception as error:  # e.g. a script without `if __name__ == "__main__":`
        raise ExecutorStartError(
            f"could not start a Dask LocalCluster of {options.local_workers} workers "
            f"({type(error).__name__}: {error}); in a script, the code that starts one must "
            "be under `if __name__ == '__main__':` (the workers are spawned processes)") \
            from error
    client = client_class(cluster, set_as_default=False)
    _log.info("started a Dask LocalCluster: %s", options.describe())
    return DaskExecutor(client, options.worker_wait_s, cluster, options.describe())
