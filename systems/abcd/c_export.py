r"""A compact controller as one self-contained C header: grid, tables, automaton, lookup.

``c_header(compact, prefix)`` returns the text of a C99 header (``write_c_header``
writes it) that needs only ``<math.h>`` and ``<stdint.h>``: the grid
parameters (origin, eta, counts, periodic dimensions), the window, the input
alphabet and the goal input as ``static const`` arrays, the two tables of
``CompactController`` (dense or run-length, in their stored dtypes), and
three ``static inline`` functions::

    int64_t PREFIX_position(const double *x);  /* window position of x's cell, or -1 */
    int     PREFIX_lookup(const double *x, double *u);
    int32_t PREFIX_value(const double *x);     /* V of x's cell, or -1 */

For an automaton-carrying ``CompactProductController`` the header also holds
the label-class table, the automaton's transitions ``PREFIX_delta[C][Q]`` and its
accepting states, and the functions take the automaton state q::

    int PREFIX_start(const double *x);           /* q_0 = delta(q_init, L(x_0)) */
    int PREFIX_advance(int q, const double *x);  /* q_k = delta(q_(k-1), L(x_k)) */
    int PREFIX_lookup(int q, const double *x, double *u);
    int32_t PREFIX_value(int q, const double *x);
    int PREFIX_step(int *q, const double *x, double *u);  /* one sample: both */

as ``CompactProductController``'s ``start``, ``advance`` and ``lookup`` (q =
``PREFIX_LOST``, -1, once the play left the winning product states; ``PREFIX_step``
starts from q = ``PREFIX_NOT_STARTED``, -2, and keeps q in the caller's variable, as
``ProductLookupController`` keeps it as discrete state).

``PREFIX_lookup`` writes the input for the state x (n doubles) into u
(m doubles) and returns ``PREFIX_ACTIVE`` (0), ``PREFIX_GOAL`` (1: a goal
cell; ``goal_input`` for reach, the kept goal's safety input for
reach-and-stay) or ``PREFIX_NO_INPUT`` (-1: outside the grid, the window or
the winning domain, or a non-finite component; u is left unchanged). These
are ``STATUS_ACTIVE``, ``STATUS_GOAL`` and ``STATUS_OUTSIDE``.

The quantizer is the toolkit's (``UniformGrid.point_to_multi``), operation for
operation in IEEE double precision:

.. math:: s_j = \lfloor ((x_j - o_j) + \eta_j / 2) / \eta_j \rfloor,

the cell index s_j if 0 <= s_j < N_j, and on a periodic dimension
s_j mod N_j (the non-negative remainder). The constants are printed with
Python's shortest round-trip ``repr``, which C's ``strtod`` reads back to the
same doubles, so the C lookup returns the toolkit's input on every state (C99
forbids contracting a*b+c into an FMA only with ``-ffp-contract=off``, GCC's
default under ``-std=c99``).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from systems.abcd.cell_table import CellTable
from systems.abcd.compact_controller import (
    SYMBOL_FIRST_INPUT,
    SYMBOL_GOAL,
    CompactController,
    window_strides,
)
from systems.abcd.compact_product_controller import CompactProductController
from systems.abcd.synthesis import STAY_SPECIFICATIONS
from systems.errors import ParameterError
from systems.validation import instance_of

C_TYPES = {np.dtype(np.uint8): "uint8_t", np.dtype(np.uint16): "uint16_t",
           np.dtype(np.uint32): "uint32_t", np.dtype(np.uint64): "uint64_t"}
"""The C type of each unsigned table dtype."""

PER_LINE = 16
"""Numbers per line of an emitted array."""

_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


def c_header(compact: CompactController | CompactProductController,
             prefix: str = "abcd") -> str:
    """The C99 header of ``compact`` (module docstring); names start with ``prefix``."""
    instance_of(compact, "c_header: compact", (CompactController, CompactProductController))
    if not isinstance(prefix, str) or not _IDENTIFIER.match(prefix):
        raise ParameterError(f"c_header: prefix {prefix!r} is not a C identifier; give letters, "
                             "digits and underscores, not starting with a digit")
    p, P = prefix.lower(), prefix.upper()
    grid = compact.grid
    parts = [_preamble(compact, p, P),
             _array(f"{p}_origin", "double", grid.origin),
             _array(f"{p}_eta", "double", grid.eta),
             _array(f"{p}_counts", "int64_t", grid.counts),
             _array(f"{p}_periodic", "int", np.array(grid.periodic, dtype=np.int64)),
             _array(f"{p}_window_lower", "int64_t", compact.window_lower),
             _array(f"{p}_window_counts", "int64_t", compact.window_counts),
             _array(f"{p}_window_strides", "int64_t", window_strides(compact.window_counts)),
             _array(f"{p}_inputs", "double", compact.inputs.reshape(-1)),
             _array(f"{p}_goal_input", "double", compact.goal_input),
             _table(f"{p}_symbol", compact.symbols),
             _table(f"{p}_value", compact.values),
             _position_function(p, P)]
    if isinstance(compact, CompactProductController):
        parts += [_table(f"{p}_class", compact.classes),
                  _array(f"{p}_delta", C_TYPES[compact.transitions.dtype],
                         compact.transitions.reshape(-1)),
                  _array(f"{p}_accepting", "int", compact.accepting.astype(np.int64)),
                  _automaton_functions(p, P), _product_lookup_functions(p, P)]
    else:
        parts.append(_lookup_functions(p, P))
    return "\n".join(parts) + f"\n#endif /* {P}_CONTROLLER_H */\n"


def write_c_header(compact: CompactController | CompactProductController, path: str | Path,
                   prefix: str = "abcd") -> Path:
    """Write ``c_header(compact, prefix)`` to ``path``; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(c_header(compact, prefix))
    return path


def _preamble(compact, p: str, P: str) -> str:
    plant = compact.plant_identity.get("name", "unknown plant")
    product = isinstance(compact, CompactProductController)
    task = f"{compact.condition}: {compact.description}" if product else compact.specification
    usage = (f" * int {p}_step(int *q, const double x[{P}_N], double u[{P}_M]), q starting at\n"
             f" * {P}_NOT_STARTED, returns" if product else
             f" * int {p}_lookup(const double x[{P}_N], double u[{P}_M]) returns")
    text = (f"/* Abstraction-based controller for {plant}: {task}, tau = {compact.tau!r} s,\n"
            f" * guarantee {'continuous' if compact.inter_sample else 'at the samples'}; "
            f"inputs chosen by {compact.rule}.\n"
            f" * Generated by systems.abcd.c_export; C99, needs <math.h> and <stdint.h>.\n"
            f"{usage} {P}_ACTIVE, {P}_GOAL or {P}_NO_INPUT (u unchanged). */\n"
            f"#ifndef {P}_CONTROLLER_H\n#define {P}_CONTROLLER_H\n\n"
            "#include <math.h>\n#include <stdint.h>\n\n"
            f"#define {P}_N {compact.grid.dim}\n"
            f"#define {P}_M {compact.inputs.shape[1]}\n"
            f"#define {P}_NUM_INPUTS {compact.inputs.shape[0]}\n"
            f"#define {P}_TAU {compact.tau!r}\n"
            f"#define {P}_ACTIVE 0\n#define {P}_GOAL 1\n#define {P}_NO_INPUT (-1)\n"
            f"#define {P}_SYMBOL_GOAL {SYMBOL_GOAL}\n"
            f"#define {P}_SYMBOL_FIRST_INPUT {SYMBOL_FIRST_INPUT}\n"
            f"#define {P}_WINDOW_SIZE INT64_C({compact.window_size})\n")
    if not product:
        return text + f"#define {P}_STAY {int(compact.specification in STAY_SPECIFICATIONS)}\n"
    return text + (f"#define {P}_Q {compact.num_states}\n"
                   f"#define {P}_INITIAL_STATE {int(compact.initial_state)}\n"
                   f"#define {P}_CO_SAFE {int(compact.condition == 'co_safe')}\n"
                   f"#define {P}_LOST (-1)\n#define {P}_NOT_STARTED (-2)\n")


def _number(value, ctype: str) -> str:
    if ctype == "double":
        return repr(float(value))
    if ctype == "int64_t":
        return f"INT64_C({int(value)})"
    return str(int(value))


def _array(name: str, ctype: str, values) -> str:
    values = np.asarray(values).reshape(-1)
    items = [_number(v, ctype) for v in values.tolist()]
    lines = [", ".join(items[i:i + PER_LINE]) for i in range(0, len(items), PER_LINE)]
    body = ",\n    ".join(lines)
    return f"static const {ctype} {name}[{values.size}] = {{\n    {body}\n}};"


def _table(name: str, table: CellTable) -> str:
    """The arrays of one table and its accessor ``name_at(position)``."""
    ctype = C_TYPES[table.entries.dtype]
    if table.encoding == "dense":
        return (_array(f"{name}_entries", ctype, table.entries)
                + f"\nstatic inline uint64_t {name}_at(int64_t position) {{\n"
                f"    return (uint64_t){name}_entries[position];\n}}\n")
    runs = table.entries.size
    return (_array(f"{name}_starts", C_TYPES[table.starts.dtype], table.starts) + "\n"
            + _array(f"{name}_entries", ctype, table.entries)
            + f"\n/* Run-length: the entry of the last run starting at or before position. */\n"
            f"static inline uint64_t {name}_at(int64_t position) {{\n"
            f"    int64_t low = 0, high = {runs - 1};\n"
            "    while (low < high) {\n"
            "        int64_t middle = low + (high - low + 1) / 2;\n"
            f"        if ((int64_t){name}_starts[middle] <= position) low = middle;\n"
            "        else high = middle - 1;\n"
            "    }\n"
            f"    return (uint64_t){name}_entries[low];\n}}\n")


def _position_function(p: str, P: str) -> str:
    return f"""
/* Window position of the cell of x, or -1 outside the grid or the window. */
static inline int64_t {p}_position(const double *x) {{
    int64_t position = 0;
    int j;
    for (j = 0; j < {P}_N; ++j) {{
        double s, r;
        int64_t k;
        if (!isfinite(x[j])) return -1;
        s = floor(((x[j] - {p}_origin[j]) + 0.5 * {p}_eta[j]) / {p}_eta[j]);
        if ({p}_periodic[j]) {{
            r = fmod(s, (double){p}_counts[j]);
            if (r < 0.0) r += (double){p}_counts[j];
            if (!(r >= 0.0 && r < (double){p}_counts[j])) return -1;
            k = (int64_t)r;
        }} else {{
            if (!(s >= 0.0 && s < (double){p}_counts[j])) return -1;
            k = (int64_t)s;
        }}
        k -= {p}_window_lower[j];
        if (k < 0 || k >= {p}_window_counts[j]) return -1;
        position += k * {p}_window_strides[j];
    }}
    return position;
}}
"""


def _lookup_functions(p: str, P: str) -> str:
    return f"""
/* The input for state x (n values) into u (m values): {P}_ACTIVE, {P}_GOAL, or
 * {P}_NO_INPUT (outside the winning domain; u unchanged). */
static inline int {p}_lookup(const double *x, double *u) {{
    int64_t position = {p}_position(x);
    uint64_t symbol;
    const double *source;
    int i;
    if (position < 0) return {P}_NO_INPUT;
    symbol = {p}_symbol_at(position);
    if (symbol == 0) return {P}_NO_INPUT;
    source = symbol == {P}_SYMBOL_GOAL ? {p}_goal_input
        : {p}_inputs + (symbol - {P}_SYMBOL_FIRST_INPUT) * {P}_M;
    for (i = 0; i < {P}_M; ++i) u[i] = source[i];
    if (symbol == {P}_SYMBOL_GOAL) return {P}_GOAL;
    if ({P}_STAY && {p}_value_at(position) == 0) return {P}_GOAL;
    return {P}_ACTIVE;
}}

/* The worst-case samples to the goal from x's cell, or -1 outside the winning domain. */
static inline int32_t {p}_value(const double *x) {{
    int64_t position = {p}_position(x);
    if (position < 0 || {p}_symbol_at(position) == 0) return -1;
    return (int32_t){p}_value_at(position);
}}
"""


def _automaton_functions(p: str, P: str) -> str:
    return f"""
/* The label class of x's cell (its window position in *position), or -1 off the kept cells. */
static inline int64_t {p}_kept(const double *x, int64_t *position) {{
    int64_t k = {p}_position(x);
    uint64_t label;
    if (k < 0) return -1;
    label = {p}_class_at(k);
    if (label == 0) return -1;
    *position = k;
    return (int64_t)label - 1;
}}

/* A completed co-safe task: q accepting, kept wherever x goes. */
static inline int {p}_done(int q) {{
    return {P}_CO_SAFE && q >= 0 && q < {P}_Q && {p}_accepting[q];
}}

/* q_k = delta(q_(k-1), L(x_k)), or {P}_LOST (q lost, or x off the kept cells). */
static inline int {p}_advance(int q, const double *x) {{
    int64_t position, label;
    if ({p}_done(q)) return q;
    if (q < 0 || q >= {P}_Q) return {P}_LOST;
    label = {p}_kept(x, &position);
    if (label < 0) return {P}_LOST;
    return (int){p}_delta[label * {P}_Q + q];
}}

/* q_0 = delta(q_init, L(x_0)). */
static inline int {p}_start(const double *x) {{
    return {p}_advance({P}_INITIAL_STATE, x);
}}
"""


def _product_lookup_functions(p: str, P: str) -> str:
    return f"""
/* The input at (q, x) into u: {P}_ACTIVE, {P}_GOAL (task done: the goal input) or
 * {P}_NO_INPUT ((q, x) loses; u unchanged). */
static inline int {p}_lookup(int q, const double *x, double *u) {{
    int64_t position, label;
    uint64_t symbol;
    const double *source = {p}_goal_input;
    int i, status = {P}_GOAL;
    if (!{p}_done(q)) {{
        if (q < 0 || q >= {P}_Q) return {P}_NO_INPUT;
        label = {p}_kept(x, &position);
        if (label < 0) return {P}_NO_INPUT;
        symbol = {p}_symbol_at(q * {P}_WINDOW_SIZE + position);
        if (symbol == 0) return {P}_NO_INPUT;
        if (symbol != {P}_SYMBOL_GOAL)
            source = {p}_inputs + (symbol - {P}_SYMBOL_FIRST_INPUT) * {P}_M;
        status = {P}_ACTIVE;
    }}
    for (i = 0; i < {P}_M; ++i) u[i] = source[i];
    return status;
}}

/* V(q, x): worst-case samples to (the next) acceptance; 0 once done, -1 where it loses. */
static inline int32_t {p}_value(int q, const double *x) {{
    int64_t position, label, at;
    if ({p}_done(q)) return 0;
    if (q < 0 || q >= {P}_Q) return -1;
    label = {p}_kept(x, &position);
    if (label < 0) return -1;
    at = q * {P}_WINDOW_SIZE + position;
    if ({p}_symbol_at(at) == 0) return -1;
    return (int32_t){p}_value_at(at);
}}

/* One sample: advance the automaton kept in *q ({P}_NOT_STARTED before the first sample)
 * and look the input up; where (q, x) loses, *q becomes {P}_LOST for good. */
static inline int {p}_step(int *q, const double *x, double *u) {{
    int status;
    *q = *q == {P}_NOT_STARTED ? {p}_start(x) : {p}_advance(*q, x);
    status = {p}_lookup(*q, x, u);
    if (status == {P}_NO_INPUT) *q = {P}_LOST;
    return status;
}}
"""
