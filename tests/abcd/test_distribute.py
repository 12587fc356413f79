"""Abstraction chunks on a caller's executor: the in-process result, bit for bit."""

from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from dataclasses import replace
from multiprocessing import get_context

import numpy as np
import pytest

from systems.abcd import (
    AbstractionOptions,
    GrowthBound,
    PlantAbstractionOptions,
    UniformGrid,
    abstract_plant,
    compute_abstraction,
)
from systems.box import Box
from systems.errors import ParameterError, ParameterTypeError
from systems.plants import Pendulum
from tests.abcd.kernels.test_compiled_field import assert_same_abstraction

pytestmark = pytest.mark.timeout(600)


def _pendulum_case(kernel: str, inter_sample: bool = False):
    plant = Pendulum(input_limit=4.0)
    grid = UniformGrid.from_box(Box([2.6, -1.0], [3.6, 1.0]), [0.01, 0.05])
    inputs = UniformGrid.from_box(plant.input_box, [1.0])
    avoid = grid.cells_meeting(Box([3.0, -0.2], [3.05, 0.2]))
    domain = ~grid.cells_meeting(Box([3.3, 0.5], [3.4, 1.0]))
    options = PlantAbstractionOptions(
        AbstractionOptions(tau=0.02, kernel=kernel, chunk_pairs=4096, inter_sample=inter_sample),
        disturbance_bound=[0.01, 0.01])
    return plant, grid, inputs, options, domain, avoid


@pytest.mark.parametrize("kernel, inter_sample", [("compiled", False), ("numpy", False),
                                                  ("numpy", True)])
@pytest.mark.slow
def test_a_two_worker_process_pool_gives_the_local_abstraction(kernel, inter_sample):
    plant, grid, inputs, options, domain, avoid = _pendulum_case(kernel, inter_sample)
    local = abstract_plant(plant, grid, inputs, options, domain=domain, avoid=avoid)
    seen = []
    with ProcessPoolExecutor(2, mp_context=get_context("spawn")) as pool:
        remote = abstract_plant(plant, grid, inputs, options, domain=domain, avoid=avoid,
                                progress=lambda label, done, total: seen.append(done),
                                executor=pool)
    assert_same_abstraction(local, remote)
    cells_per_chunk = options.abstraction.chunk_pairs // local.num_inputs
    assert seen[-1] == local.num_cells and len(seen) == -(-local.num_cells // cells_per_chunk)
    assert local.valid_pairs.any() and not local.valid_pairs.all()


def test_a_failing_chunk_raises_in_the_caller():
    plant = Pendulum()
    grid = UniformGrid.from_box(Box([-1e5, -1.0], [1e5, 1.0]), [1.0, 0.5])

    def too_fast(X, U):
        return np.stack([1e5 * np.ones(len(X)), 0 * X[:, 1]], axis=1)

    growth = GrowthBound(matrix=lambda u, box: np.zeros((2, 2)))
    with ThreadPoolExecutor(2) as pool, pytest.raises(ParameterError, match="32767 cells"):
        compute_abstraction(too_fast, grid, np.zeros((1, 1)), growth,
                            AbstractionOptions(tau=1.0, kernel="numpy", chunk_pairs=1000),
                            executor=pool)
    del plant


def test_the_executor_is_checked():
    plant, grid, inputs, options, domain, avoid = _pendulum_case("numpy")
    with pytest.raises(ParameterTypeError, match="executor"):
        abstract_plant(plant, grid, inputs, options, executor="dask")


@pytest.mark.slow
def test_a_dask_local_cluster_gives_the_local_abstraction():
    distributed = pytest.importorskip("distributed")
    plant, grid, inputs, options, domain, avoid = _pendulum_case("compiled")
    options = replace(options, abstraction=replace(options.abstraction, chunk_pairs=1 << 14))
    local = abstract_plant(plant, grid, inputs, options, domain=domain, avoid=avoid)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        remote = abstract_plant(plant, grid, inputs, options, domain=domain, avoid=avoid,
                                executor=client.get_executor())
    assert_same_abstraction(local, remote)


@pytest.mark.filterwarnings("ignore:This process .* is multi-threaded:DeprecationWarning")
def test_a_fork_pool_after_compiled_kernels_ran_here():
    """numba's GNU OpenMP layer would kill forked children that start a parallel kernel; the
    kernels run on numba's workqueue layer (``kernels.numba_threads``), which survives fork.
    (A user's own fork pool, on purpose: the toolkit itself never forks a process whose
    threads run, and Python warns that this one does.)"""
    import numba

    plant, grid, inputs, options, domain, avoid = _pendulum_case("compiled")
    local = abstract_plant(plant, grid, inputs, options, domain=domain, avoid=avoid)
    assert numba.threading_layer() == "workqueue"
    with ProcessPoolExecutor(2, mp_context=get_context("fork")) as pool:
        remote = abstract_plant(plant, grid, inputs, options, domain=domain, avoid=avoid,
                                executor=pool)
    assert_same_abstraction(local, remote)


def test_threads_take_turns_on_the_parallel_kernels():
    plant, grid, inputs, options, domain, avoid = _pendulum_case("compiled")
    local = abstract_plant(plant, grid, inputs, options, domain=domain, avoid=avoid)
    with ThreadPoolExecutor(3) as pool:
        remote = abstract_plant(plant, grid, inputs, options, domain=domain, avoid=avoid,
                                executor=pool)
    assert_same_abstraction(local, remote)
