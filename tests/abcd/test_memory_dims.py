"""The memory bound stays honest past three dimensions: refusal before allocation at the 4-D
and 5-D case sizes, estimates above the measured peaks of the compiled kernels and fixed points."""

import tracemalloc
from dataclasses import replace

import numpy as np
import pytest

from systems.abcd import SynthesisOptions, abstract_plant, solve_reach
from systems.abcd import catalog as abcd_cases
from systems.abcd.memory import BYTES_PER_PAIR_PER_DIM, synthesis_bytes
from systems.errors import MemoryLimitError

REFUSAL_ALLOCATION_BYTES = 8 * 2**20
"""A refused problem may allocate no more than this (the alphabet, small vectors)."""


def _with_limit(setup, limit):
    abstraction = replace(setup.options.abstraction, memory_limit_bytes=limit)
    return replace(setup.options, abstraction=abstraction)


def _refusal(setup, limit):
    tracemalloc.start()
    try:
        abstract_plant(setup.plant, setup.grid, setup.input_grid, _with_limit(setup, limit),
                       domain=setup.domain, avoid=setup.avoid)
    except MemoryLimitError as error:
        return error, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    raise AssertionError("not refused")


@pytest.mark.parametrize("name, cells, bytes_per_pair", [("double_integrator_4d", 1_147_041, 16),
                                                         ("car_5d", 3_160_157, 20)])
def test_refusal_is_exact_before_allocating_at_the_case_sizes(name, cells, bytes_per_pair):
    setup = abcd_cases.setup_case(name, False)
    assert setup.grid.num_cells == cells and setup.input_grid.num_cells == 25
    assert bytes_per_pair == BYTES_PER_PAIR_PER_DIM * setup.grid.dim
    first, _ = _refusal(setup, 2**20)  # above the input alphabet's own check
    need = first.required_bytes
    assert need >= cells * 25 * bytes_per_pair  # the stored relation alone
    error, peak = _refusal(setup, need - 1)  # one byte short: refused, nothing big allocated
    assert error.required_bytes == need and peak < REFUSAL_ALLOCATION_BYTES
    assert f"{cells:,} cells x 25 inputs" in str(error) and f"{bytes_per_pair} bytes each" \
        in str(error)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["double_integrator_4d", "car_5d"])
def test_estimates_bound_the_compiled_paths_measured_peaks(name):
    setup = abcd_cases.setup_case(name, True)
    options = _with_limit(setup, 2**40)
    first, _ = _refusal(setup, 2**20)  # above the input alphabet's own check
    abstract_plant(setup.plant, setup.grid, setup.input_grid, options, domain=setup.domain,
                   avoid=setup.avoid)  # compiles the kernel outside the measurement
    tracemalloc.start()
    try:
        a = abstract_plant(setup.plant, setup.grid, setup.input_grid, options,
                           domain=setup.domain, avoid=setup.avoid)
        abstraction_peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.reset_peak()
        held = tracemalloc.get_traced_memory()[0]
        solve_reach(a, setup.target, avoid=setup.avoid, options=SynthesisOptions())
        synthesis_peak = tracemalloc.get_traced_memory()[1] - held
    finally:
        tracemalloc.stop()
    assert abstraction_peak <= first.required_bytes, (abstraction_peak, first.required_bytes)
    window = a.grid.counts  # the domain is the whole grid
    estimate = synthesis_bytes(a.num_cells, a.num_inputs, a.grid.dim, window, a.grid.periodic,
                               chunk_pairs=0, safety=False, compiled=True)
    assert synthesis_peak <= estimate, (synthesis_peak, estimate)
    assert a.storage_bytes == a.num_cells * (a.num_inputs * 4 * a.grid.dim
                                             + np.dtype(a.grid.index_dtype).itemsize)
