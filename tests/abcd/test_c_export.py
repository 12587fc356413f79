"""The C header of a compact controller compiles with a plain C compiler and returns the
toolkit's input, status and value on thousands of random states.

On the damped rotor (``rotor_case``, not in the paper; a periodic angle): the header is
compiled with ``-std=c99 -Wall -Wextra -Werror -pedantic`` into a small driver that reads
states on stdin and writes the C lookup's answers; they must equal ``CompactController.lookup``
(and the determinized ``Controller.lookup``) bit for bit, including states outside the grid,
the window and the winning set (``NO_INPUT``, u unchanged) and non-finite ones. Skipped, with
the reason, when no C compiler is found.
"""

import shutil
import subprocess

import numpy as np
import pytest

from systems.abcd import Controller, UniformGrid
from systems.abcd.c_export import c_header, write_c_header
from systems.abcd.compact_controller import CompactController
from systems.abcd.determinize import determinize
from systems.errors import ParameterError
from tests.abcd.rotor_case import random_states, rotor_abstraction, rotor_controller

COMPILER = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2"]
UNTOUCHED = 12345.0
"""What the driver puts in u before each lookup: a NO_INPUT answer must leave it."""

DRIVER = """
#include <stdio.h>
#include <stdlib.h>
#include "controller.h"

int main(void) {
    int64_t count, i;
    double x[ROT_N], u[ROT_M];
    int32_t out[2];
    int j;
    if (fread(&count, sizeof count, 1, stdin) != 1) return 2;
    for (i = 0; i < count; ++i) {
        if (fread(x, sizeof(double), ROT_N, stdin) != ROT_N) return 3;
        for (j = 0; j < ROT_M; ++j) u[j] = UNTOUCHED;
        out[0] = rot_lookup(x, u);
        out[1] = rot_value(x);
        fwrite(out, sizeof(int32_t), 2, stdout);
        fwrite(u, sizeof(double), ROT_M, stdout);
    }
    return 0;
}
""".replace("UNTOUCHED", repr(UNTOUCHED))

needs_compiler = pytest.mark.skipif(COMPILER is None, reason="no C compiler (cc, gcc or clang) "
                                                              "on PATH")


def compile_driver(compact, directory):
    write_c_header(compact, directory / "controller.h", prefix="rot")
    (directory / "driver.c").write_text(DRIVER)
    program = directory / "driver"
    done = subprocess.run([COMPILER, *FLAGS, "-o", str(program), str(directory / "driver.c"),
                           "-lm"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return program


def run_driver(program, states, m):
    data = np.array([len(states)], dtype=np.int64).tobytes() + states.astype(float).tobytes()
    done = subprocess.run([str(program)], input=data, capture_output=True)
    assert done.returncode == 0, done.stderr
    rows = np.frombuffer(done.stdout, dtype=np.dtype([("code", "<i4", 2), ("u", "<f8", m)]))
    assert rows.size == len(states)
    return rows["code"][:, 0], rows["code"][:, 1], rows["u"]


@needs_compiler
@pytest.mark.parametrize("specification, encoding", [
    ("reach_avoid", "smallest"), ("reach_avoid", "dense"), ("reach_avoid_stay", "runs"),
    ("safe", "smallest")])
def test_c_lookup_returns_the_toolkits_input(tmp_path, specification, encoding):
    _, grid, a, _, _ = rotor_abstraction()
    c = rotor_controller(specification)
    compact = CompactController.from_controller(c, a, encoding)
    program = compile_driver(compact, tmp_path)
    states = random_states(grid, 6000, np.random.default_rng(11))
    status, value, u = run_driver(program, states, c.inputs.shape[1])
    expected_u, expected_status, expected_value = compact.lookup(states)
    np.testing.assert_array_equal(status, expected_status)
    np.testing.assert_array_equal(value, expected_value)
    outside = expected_status < 0
    np.testing.assert_array_equal(u[~outside], expected_u[~outside])
    assert np.all(u[outside] == UNTOUCHED)
    # The same answers as the determinized controller the toolkit runs in Drake.
    single_u, single_status, _ = determinize(c, a).lookup(states)
    np.testing.assert_array_equal(single_status, status)
    np.testing.assert_array_equal(single_u[~outside], u[~outside])
    assert outside.sum() > 500 and (~outside).sum() > 500
    if specification != "safe":
        assert np.any(status == 1)


def test_header_is_self_contained_and_the_prefix_checked():
    _, _, a, _, _ = rotor_abstraction()
    compact = CompactController.from_controller(rotor_controller("reach_avoid"), a, "runs")
    text = c_header(compact, "rotor_ctrl")
    includes = [line for line in text.splitlines() if line.startswith("#include")]
    assert includes == ["#include <math.h>", "#include <stdint.h>"]
    assert "static inline int rotor_ctrl_lookup(const double *x, double *u)" in text
    assert f"rotor_ctrl_symbol_starts[{compact.symbols.num_runs}]" in text
    with pytest.raises(ParameterError, match="not a C identifier"):
        c_header(compact, "9lives")


def random_controller(n, periodic, m, rng):
    """A reach-and-stay-like Controller of random cells, values and inputs on a random grid
    (no synthesis: the export is checked for any table, any dimension)."""
    counts = rng.integers(3, 12, size=n)
    eta = rng.uniform(0.05, 0.7, size=n)
    grid = UniformGrid(rng.uniform(-2.0, 2.0, size=n), eta, counts, tuple(periodic))
    cells = np.sort(rng.choice(grid.num_cells, size=grid.num_cells // 3, replace=False))
    M = int(rng.integers(2, 300))
    inputs = rng.uniform(-1.0, 1.0, size=(M, m))
    value = np.repeat(rng.integers(0, 600, size=cells.size // 4 + 1), 4)[:cells.size]
    index = np.repeat(rng.integers(0, M, size=cells.size // 3 + 1), 3)[:cells.size]
    index = np.where(value == 0, -1, index).astype(np.int32)
    allowed = np.zeros((cells.size, M), dtype=bool)
    allowed[np.flatnonzero(index >= 0), index[index >= 0]] = True
    return Controller("reach", grid, inputs, 0.1, cells, value.astype(np.int32), index, allowed,
                      inputs[0])


@needs_compiler
@pytest.mark.parametrize("n, periodic, m, seed", [
    (1, [False], 1, 0), (3, [False, True, False], 2, 1), (4, [True, False, False, True], 3, 2)])
def test_c_lookup_of_any_table_in_any_dimension(tmp_path, n, periodic, m, seed):
    rng = np.random.default_rng(seed)
    c = random_controller(n, periodic, m, rng)
    compact = CompactController.from_controller(c)
    largest_symbol = c.inputs.shape[0] + 1
    assert compact.symbols.entries.dtype == (np.uint8 if largest_symbol <= 255 else np.uint16)
    program = compile_driver(compact, tmp_path)
    states = random_states(c.grid, 3000, rng)
    status, value, u = run_driver(program, states, m)
    expected_u, expected_status, expected_value = c.lookup(states)
    np.testing.assert_array_equal(status, expected_status)
    np.testing.assert_array_equal(value, expected_value)
    inside = expected_status >= 0
    np.testing.assert_array_equal(u[inside], expected_u[inside])
    assert np.all(u[~inside] == UNTOUCHED) and inside.sum() > 100
