"""Choosing the executor: options checked, the local default, an existing or empty cluster."""

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from distributed import LocalCluster
from pydrake.systems.primitives import MatrixGain

from diagrams.closed_loop import assemble_closed_loop
from diagrams.monte_carlo import MonteCarloOptions, MonteCarloSamples, run_monte_carlo
from diagrams.tracking_judge import TrackingJudge
from systems.box import Box
from systems.errors import ExecutorStartError, ParameterError, ParameterTypeError
from systems.executors import (
    DASK,
    LOCAL,
    LOCAL_CLUSTER_HTTP,
    DaskExecutor,
    ExecutorOptions,
    InProcessExecutor,
    executor_kind,
    open_executor,
)
from systems.plants import Plant

pytestmark = pytest.mark.timeout(300)  # a hang guard: a regression fails, CI does not stall

CONNECT_TIMEOUT_S = 1.0
CLOSED_PORT = "tcp://127.0.0.1:9"  # the discard port: nothing listens there


class _Decay:
    def build(self):
        plant = Plant("decay", _decay, ("x",), ("u",), Box([-np.inf], [np.inf]))
        return assemble_closed_loop(plant, MatrixGain(np.array([[-1.0]])))


def _decay(x, u):
    return [-x[0] + u[0]]


def test_the_default_is_the_runners_own_local_pool():
    options = ExecutorOptions()
    assert options.kind == LOCAL and options.describe() == "local"
    with open_executor(options) as executor:
        assert executor is None
    assert executor_kind(None) == LOCAL and executor_kind(InProcessExecutor()) == LOCAL


@pytest.mark.parametrize("changes, error, message", [
    ({"kind": "spark"}, ParameterError, "kind must be one of"),
    ({"kind": "local", "scheduler": "tcp://host:8786"}, ParameterError, "needs kind 'dask'"),
    ({"kind": "dask", "scheduler": 8786}, ParameterTypeError, "address string"),
    ({"kind": "dask", "scheduler": "tcp:// host:8786"}, ParameterError, "not a scheduler"),
    ({"kind": "dask", "scheduler": ""}, ParameterError, "not a scheduler"),
    ({"kind": "dask", "scheduler": "tcp://h:1", "workers": 2}, ParameterError, "drop workers"),
    ({"kind": "dask", "workers": 0}, ParameterError, "workers must be >= 1"),
    ({"kind": "dask", "threads_per_worker": 1.5}, ParameterTypeError, "must be an integer"),
    ({"kind": "dask", "worker_wait_s": float("nan")}, ParameterError, "worker_wait_s"),
])
def test_bad_options_are_refused_naming_the_field(changes, error, message):
    with pytest.raises(error, match=message):
        ExecutorOptions(**changes)


def test_descriptions_name_the_backend():
    assert ExecutorOptions(kind=DASK, workers=3).describe() == \
        "dask LocalCluster (3 workers x 1 thread)"
    assert ExecutorOptions(kind=DASK, scheduler="tcp://10.0.0.5:8786").describe() == \
        "dask tcp://10.0.0.5:8786"


def test_a_scheduler_that_does_not_answer_is_a_clear_error():
    options = ExecutorOptions(kind=DASK, scheduler=CLOSED_PORT,
                              connect_timeout_s=CONNECT_TIMEOUT_S)
    start = time.perf_counter()
    with pytest.raises(ExecutorStartError, match="no Dask scheduler answered at"):
        with open_executor(options):
            pass
    assert time.perf_counter() - start < 30 * CONNECT_TIMEOUT_S


@pytest.mark.slow
def test_a_cluster_without_workers_is_a_clear_error():
    with LocalCluster(n_workers=0, dashboard_address=LOCAL_CLUSTER_HTTP) as empty:
        options = ExecutorOptions(kind=DASK, scheduler=empty.scheduler_address,
                                  worker_wait_s=1.0)
        with pytest.raises(ExecutorStartError, match="has no worker after 1 s"):
            with open_executor(options):
                pass


@pytest.mark.slow
def test_an_existing_cluster_runs_the_batch_and_outlives_the_block():
    samples = MonteCarloSamples(np.linspace(-1.0, 1.0, 6)[:, None], np.zeros(6), np.full(6, 3.0),
                                np.arange(6))
    judge, options = TrackingJudge(np.zeros(1), 1e-1), MonteCarloOptions(chunk_size=2)
    expected = run_monte_carlo(_Decay(), judge, samples, options, executor=InProcessExecutor())
    with LocalCluster(n_workers=1, threads_per_worker=1,
                      dashboard_address=LOCAL_CLUSTER_HTTP) as existing:
        address = existing.scheduler_address
        with open_executor(ExecutorOptions(kind=DASK, scheduler=address)) as executor:
            assert isinstance(executor, DaskExecutor) and executor_kind(executor) == DASK
            result = run_monte_carlo(_Decay(), judge, samples, options, executor=executor)
        assert result.backend == f"dask {address}" and result.workers == 1
        np.testing.assert_array_equal(result.final_states, expected.final_states)
        np.testing.assert_array_equal(result.metrics, expected.metrics)
        assert executor.client.status == "closed"  # our client, not their cluster
        assert len(existing.scheduler_info["workers"]) == 1


@pytest.mark.parametrize("address, message", [
    ("inproc://nothing", "its scheme 'inproc' is not one of a remote scheduler's"),
    ("ucx://127.0.0.1:8786", "its scheme 'ucx' is not one of"),
    ("tcp://", "needs a host and a port"),
    ("tcp://127.0.0.1", "needs a host and a port"),
    ("tcp://127.0.0.1:99999", "needs a host and a port in 1..65535"),
])
def test_an_address_that_is_no_remote_scheduler_is_refused_before_connecting(address, message):
    with pytest.raises(ParameterError, match=message):
        ExecutorOptions(kind=DASK, scheduler=address)


def test_addresses_of_every_remote_scheme_are_accepted():
    for address in ("tcp://10.0.0.5:8786", "tls://host:8786", "ws://host:8786",
                    "wss://host:8786", "host:8786", "tcp://[::1]:8786"):
        assert ExecutorOptions(kind=DASK, scheduler=address).scheduler == address


_HALF_MADE_CLIENT = """
import socket, sys, threading, time
from systems.errors import ExecutorStartError
from systems.executors import DASK, ExecutorOptions, open_executor
listener = socket.socket()
listener.bind(("127.0.0.1", 0))
listener.listen(8)
port = listener.getsockname()[1]
for address in ("tls://127.0.0.1:1", f"tls://127.0.0.1:{port}"):
    try:
        with open_executor(ExecutorOptions(kind=DASK, scheduler=address,
                                           connect_timeout_s=20.0)):
            pass
    except ExecutorStartError as error:
        print("refused:", error)
print("threads:", threading.active_count())
"""


def test_a_tls_address_without_tls_fails_fast_and_leaves_no_client_to_stall_at_exit():
    """A Client whose constructor raised (TypeError: no TLS context) used to wait twice its
    timeout in ``__del__`` (40 s here) and to leave its event-loop thread running."""
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", _HALF_MADE_CLIENT], capture_output=True,
                          text=True, timeout=120, cwd=Path(__file__).resolve().parents[1])
    elapsed = time.perf_counter() - start
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith("refused: no Dask scheduler answered") and \
        "Connection refused" in lines[0]
    assert lines[1].startswith("refused:") and "TypeError" in lines[1] and \
        "TLS configuration" in lines[1]
    assert lines[2] == "threads: 1"
    assert "Client.__del__" not in done.stderr and elapsed < 20.0
