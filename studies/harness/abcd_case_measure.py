"""What ``studies.bench.abcd`` measures around a case's reach game: kernels loaded before the
clocks start, the memory estimate, the runs beside it (numpy's kernel and fixed point on SCOTS's
vehicle, the "before" of the compiled ones, in the same process; safety on the 4-D case), and the
controller's size as a list, as dense window tables, compactly encoded and as a C header."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from systems.abcd import (
    GrowthBound,
    abstract_plant,
    check_abstraction_size,
    solve_reach,
    solve_safe,
)
from systems.abcd.abstraction import planned_kernel
from systems.abcd.c_export import c_header
from systems.abcd.compact_controller import CompactController
from systems.abcd.kernels import compiled_game
from systems.abcd.kernels.compiled_field import CompiledField
from systems.abcd.memory import synthesis_bytes
from systems.abcd.successor import invariant_dimensions
from systems.errors import MemoryLimitError


def prepare(setup) -> tuple[float, str]:
    """Load or compile the kernels the case will use: (seconds, the abstraction's kernel)."""

    field = CompiledField(setup.plant)
    kernel = planned_kernel(field, setup.grid, setup.input_grid.centers(),
                            setup.options.abstraction, setup.domain,
                            invariant_dimensions(setup.plant))
    seconds = compiled_game.prepare()
    if kernel == "compiled":
        seconds += field.prepare()
    return seconds, kernel


def estimate_mb(setup, abstraction) -> float:
    """The refuse-first estimates of the abstraction and of its reach game, MiB."""

    options = replace(setup.options.abstraction, memory_limit_bytes=1)
    try:
        check_abstraction_size(setup.plant.f_batch, setup.grid, abstraction.inputs,
                               _growth_of(setup), options, setup.domain, setup.avoid,
                               invariant_dimensions(setup.plant))
        need = 0
    except MemoryLimitError as error:
        need = error.required_bytes
    low, high = abstraction.domain_set().window()
    game = synthesis_bytes(abstraction.num_cells, abstraction.num_inputs, abstraction.grid.dim,
                           high - low + 1, abstraction.grid.periodic, chunk_pairs=0,
                           safety=False, compiled=True)
    return (need + game) / 2**20


def _growth_of(setup):
    return GrowthBound(matrix=setup.plant.growth_bound_matrix, box=setup.plant.state_box,
                       disturbance_bound=setup.options.disturbance_bound)


def extra_games(name: str, setup, abstraction, result, options) -> dict:
    """Figures beside the reach game: numpy's kernel and fixed point on the vehicle, safety on
    the 4-D case."""

    extra = {}
    if name == "scots_vehicle_full_rk4":
        numpy_options = replace(setup.options, abstraction=replace(setup.options.abstraction,
                                                                   kernel="numpy"))
        start = time.perf_counter()
        before = abstract_plant(setup.plant, setup.grid, setup.input_grid, numpy_options,
                                domain=setup.domain, avoid=setup.avoid)
        extra["abstraction_numpy_s"] = time.perf_counter() - start
        extra["numpy_abstraction_same"] = bool(
            np.array_equal(before.post_offset, abstraction.post_offset)
            and np.array_equal(before.post_extent, abstraction.post_extent))
        del before
        start = time.perf_counter()
        numpy_result = solve_reach(abstraction, setup.target, avoid=setup.avoid,
                                   options=replace(options, fixed_point="numpy"))
        extra["synthesis_numpy_s"] = time.perf_counter() - start
        extra["numpy_fixed_point_same_result"] = bool(
            np.array_equal(numpy_result.value, result.value)
            and np.array_equal(numpy_result.input_index, result.input_index))
    if name == "double_integrator_4d":
        safe = ~setup.avoid
        for fixed_point in ("compiled", "numpy"):
            start = time.perf_counter()
            kept = solve_safe(abstraction, safe, options=replace(options, fixed_point=fixed_point))
            extra[f"safety_{fixed_point}_s"] = time.perf_counter() - start
            extra[f"safety_{fixed_point}_winning"] = kept.num_winning
        extra["safety_s"] = extra["safety_compiled_s"]
    return extra


def controller_sizes(controller, rng: np.random.Generator, states: int = 2000) -> dict:
    """Bytes of the controller as a list, dense window tables, encoded tables and a C header.

    ``compact_lookup_same``: on ``states`` random states of the grid's box the compact
    tables answer (input, status, value) as the synthesized controller does -- its synthesis
    breaks ties by |u|^2, so determinizing it (``determinize.RULE``) keeps every input.
    """

    compact = CompactController.from_controller(controller)
    sizes = compact.sizes(controller)
    sizes["c_header_bytes"] = len(c_header(compact).encode())
    box = controller.grid.covered_box
    points = rng.uniform(box.lower, box.upper, size=(states, controller.grid.dim))
    expected, got = controller.lookup(points), compact.lookup(points)
    sizes["compact_lookup_same"] = all(np.array_equal(e, g, equal_nan=True)
                                       for e, g in zip(expected, got, strict=True))
    sizes["compact_lookup_states"] = states
    return sizes
