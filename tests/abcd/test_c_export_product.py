"""The C header of an automaton-carrying controller: the automaton in C answers as the toolkit.

The damped rotor (``rotor_case``, not in the paper) visiting A then B (a sequence, co-safe)
and A and B for ever (a recurrence, Büchi), avoiding an obstacle. The header compiles with
``-std=c99 -Wall -Wextra -Werror -pedantic``; a driver answers start, advance, lookup and
value for thousands of random (q, x), every automaton state and the lost one, and they must
equal ``CompactProductController``'s (and the ``ProductController``'s) bit for bit; a second
driver runs ``PREFIX_step`` along a closed-loop run simulated in Python and must keep the
same automaton states and inputs. Skipped, with the reason, when no C compiler is found.
"""

import subprocess

import numpy as np
import pytest

from systems.abcd.c_export import write_c_header
from systems.abcd.compact_product_controller import CompactProductController
from systems.abcd.determinize import determinize_product
from systems.abcd.verify import _integrate
from tests.abcd.rotor_case import (
    TAU,
    random_states,
    rotor_abstraction,
    rotor_product_controller,
)
from tests.abcd.test_c_export import COMPILER, FLAGS, UNTOUCHED, needs_compiler

DRIVER = """
#include <stdio.h>
#include "controller.h"

int main(void) {
    int64_t count, i;
    double x[ROT_N], u[ROT_M];
    int32_t q, out[4];
    int j, state = ROT_NOT_STARTED, mode;
    if (fread(&mode, sizeof mode, 1, stdin) != 1) return 2;
    if (fread(&count, sizeof count, 1, stdin) != 1) return 2;
    for (i = 0; i < count; ++i) {
        if (fread(x, sizeof(double), ROT_N, stdin) != ROT_N) return 3;
        if (fread(&q, sizeof q, 1, stdin) != 1) return 3;
        for (j = 0; j < ROT_M; ++j) u[j] = UNTOUCHED;
        if (mode == 0) {
            out[0] = ROT_start(x);
            out[1] = ROT_advance(q, x);
            out[2] = ROT_lookup(q, x, u);
            out[3] = ROT_value(q, x);
        } else {
            out[2] = ROT_step(&state, x, u);
            out[0] = state;
            out[1] = out[3] = 0;
        }
        fwrite(out, sizeof(int32_t), 4, stdout);
        fwrite(u, sizeof(double), ROT_M, stdout);
    }
    return 0;
}
""".replace("UNTOUCHED", repr(UNTOUCHED)).replace("ROT_start", "rot_start").replace(
    "ROT_advance", "rot_advance").replace("ROT_lookup", "rot_lookup").replace(
    "ROT_value", "rot_value").replace("ROT_step", "rot_step")


def _build(compact, directory):
    write_c_header(compact, directory / "controller.h", prefix="rot")
    (directory / "driver.c").write_text(DRIVER)
    program = directory / "driver"
    done = subprocess.run([COMPILER, *FLAGS, "-o", str(program), str(directory / "driver.c"),
                           "-lm"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return program


def _run(program, mode, states, q, m):
    rows = np.zeros(len(states), dtype=[("x", "<f8", states.shape[1]), ("q", "<i4")])
    rows["x"], rows["q"] = states, q
    data = (np.array([mode], dtype=np.int32).tobytes() + np.array([len(states)], np.int64)
            .tobytes() + rows.tobytes())
    done = subprocess.run([str(program)], input=data, capture_output=True)
    assert done.returncode == 0, done.stderr
    out = np.frombuffer(done.stdout, dtype=[("code", "<i4", 4), ("u", "<f8", m)])
    return out["code"], out["u"]


@needs_compiler
@pytest.mark.parametrize("condition, encoding", [("co_safe", "smallest"), ("buchi", "runs"),
                                                 ("buchi", "dense")])
def test_c_automaton_and_lookup_answer_as_the_toolkit(tmp_path, condition, encoding):
    _, grid, a, _, _ = rotor_abstraction(periodic=condition == "buchi")
    c = rotor_product_controller(condition)
    compact = CompactProductController.from_controller(c, a, encoding)
    program = _build(compact, tmp_path)
    rng = np.random.default_rng(12)
    states = random_states(grid, 6000, rng)
    q = rng.integers(-1, c.num_states, size=len(states))
    code, u = _run(program, 0, states, q, c.inputs.shape[1])
    single = determinize_product(c, a)
    for controller in (compact, single):
        np.testing.assert_array_equal(code[:, 0], controller.start(states))
        np.testing.assert_array_equal(code[:, 1], controller.advance(q, states))
        expected_u, status, value = controller.lookup(states, q)
        np.testing.assert_array_equal(code[:, 2], status)
        np.testing.assert_array_equal(code[:, 3], value)
        np.testing.assert_array_equal(u[status >= 0], expected_u[status >= 0])
    assert np.all(u[code[:, 2] < 0] == UNTOUCHED)
    assert {-1, 0}.issubset(set(code[:, 2].tolist()))


@needs_compiler
def test_c_step_follows_a_closed_loop_run(tmp_path):
    """A sampled run of the sequence task in Python; the C step keeps the same q and u."""
    plant, _, a, _, _ = rotor_abstraction(periodic=False)
    c = rotor_product_controller("co_safe")
    compact = CompactProductController.from_controller(c, a)
    program = _build(compact, tmp_path)
    centres = c.grid.centers(c.cells)
    active = np.flatnonzero(compact.lookup(centres, compact.start(centres))[1] == 0)
    x = centres[np.random.default_rng(13).choice(active, size=3, replace=False)]
    q = compact.start(x)
    states, automaton, inputs = [], [], []
    for _ in range(int(compact.lookup(x, q)[2].max()) + 3):
        u, status, _ = compact.lookup(x, q)
        states.append(x.copy()), automaton.append(q.copy()), inputs.append(u)
        x = _integrate(plant.f_batch, x, u, np.zeros((len(x), 1, 2)), TAU, 20)
        q = compact.advance(q, x)
    assert np.all(compact.accepting[automaton[-1]])  # every run did its task
    for run in range(len(x)):
        path = np.array([s[run] for s in states])
        code, u = _run(program, 1, path, np.zeros(len(path)), 1)
        np.testing.assert_array_equal(code[:, 0], [qs[run] for qs in automaton])
        np.testing.assert_array_equal(u, np.array([v[run] for v in inputs]))
