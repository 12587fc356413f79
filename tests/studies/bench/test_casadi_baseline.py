"""The CasADi baseline solves the same transcriptions: same optimum as ours from the same guess."""

import pytest

from studies.bench.casadi_baseline import CASADI_METHODS, benchmark_casadi
from systems.trajopt import (
    CollocationOptions,
    MultipleShootingOptions,
    OrthogonalCollocationOptions,
    solve_trajectory,
    straight_line,
)
from systems.trajopt.catalog import pendulum_swing_up

pytest.importorskip("casadi")

OURS = {
    "collocation": CollocationOptions(),
    "collocation_midpoint": CollocationOptions(midpoint_input=True),
    "legendre_D3": OrthogonalCollocationOptions(),
    "radau_D3": OrthogonalCollocationOptions(points="radau"),
    "multiple_shooting": MultipleShootingOptions(),
}
SAME_NLP = 1e-6
"""Relative cost agreement of two solvers on one NLP (both converge to 1e-6 optimality)."""


CASES = [(method, True) for method in CASADI_METHODS] + [
    (method, False) for method in ("collocation", "legendre_D3", "multiple_shooting")]
"""With free t_f the separated Hermite-Simpson form lands in different local optima from the
straight line (CasADi 6.70, ours 8.72 at N = 10): several optima, one guess."""


@pytest.mark.parametrize("method, fixed", CASES)
def test_same_transcription_same_optimum(method, fixed):
    problem = pendulum_swing_up(num_segments=10, fixed_time=fixed)
    theirs = benchmark_casadi(problem, method, repeats=1)
    ours = solve_trajectory(problem, OURS[method], straight_line(problem))  # CasADi's guess
    assert theirs.success and theirs.iterations > 0
    assert theirs.cost == pytest.approx(ours.cost, rel=SAME_NLP)
    assert theirs.t_f == pytest.approx(ours.t_f, rel=1e-4)
