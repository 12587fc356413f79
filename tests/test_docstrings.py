"""Library docstrings and comments state contracts, units and equations, never a measured time,
memory figure, speed-up or date (those live in generated output: the benchmarks' records, the
run directory, docs/results.md)."""

import ast
import io
import tokenize
from pathlib import Path

import pytest

from tests.measurements import COMPUTE_MEASUREMENT, measurements

ROOT = Path(__file__).resolve().parents[1]
LIBRARY = sorted(p for package in ("systems", "diagrams", "studies")
                 for p in (ROOT / package).rglob("*.py"))


def _prose(source: str) -> str:
    """Every docstring (module, class, function, attribute) and every comment of ``source``."""
    parts = []
    for node in ast.walk(ast.parse(source)):
        body = getattr(node, "body", None)
        if isinstance(body, list):
            parts += [stmt.value.value for stmt in body
                      if isinstance(stmt, ast.Expr) and isinstance(stmt.value, ast.Constant)
                      and isinstance(stmt.value.value, str)]
    parts += [tok.string for tok in tokenize.generate_tokens(io.StringIO(source).readline)
              if tok.type == tokenize.COMMENT]
    return "\n".join(parts)


@pytest.mark.parametrize("path", LIBRARY, ids=lambda p: str(p.relative_to(ROOT)))
def test_docstrings_and_comments_quote_no_measurement(path):
    quoted = measurements(_prose(path.read_text()), COMPUTE_MEASUREMENT)
    assert not quoted, f"{path.relative_to(ROOT)} quotes measurements: {quoted}"


def test_the_guard_finds_a_measurement_and_lets_a_requirement_through():
    assert measurements("The solve took 23 ms here.", COMPUTE_MEASUREMENT)
    assert measurements("numba: 2.4x faster on the cart-pole", COMPUTE_MEASUREMENT)
    assert measurements("peak 230 MB (run of 2026-12-14)", COMPUTE_MEASUREMENT)
    assert not measurements("within 2 ms per step (the budget)", COMPUTE_MEASUREMENT)
    assert not measurements("a horizon of 11 s, tau = 0.3 s", COMPUTE_MEASUREMENT)
