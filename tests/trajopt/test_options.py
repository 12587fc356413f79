"""Options: frozen, validated, unknown names rejected."""

import dataclasses

import pytest

from systems.errors import ParameterError
from systems.trajopt import (
    CollocationOptions,
    MultipleShootingOptions,
    OrthogonalCollocationOptions,
    SingleShootingOptions,
    SolverOptions,
)
from systems.trajopt.options import FULL_HESSIAN_MAX_VARIABLES


def test_unknown_solver_lists_the_valid_ones():
    with pytest.raises(ParameterError, match="snopt.*ipopt"):
        SolverOptions(solver="fmincon")


def test_unknown_option_name_raises_naming_it():
    with pytest.raises(TypeError, match="substep"):
        MultipleShootingOptions(substep=3)


def test_options_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        CollocationOptions().solver = SolverOptions(solver="ipopt")


@pytest.mark.parametrize("degree", [0, 6, 2.5])
def test_degree_outside_1_to_5_raises(degree):
    with pytest.raises(ParameterError, match="degree"):
        OrthogonalCollocationOptions(degree=degree)


def test_bad_values_raise():
    with pytest.raises(ParameterError, match="points"):
        OrthogonalCollocationOptions(points="chebyshev")
    with pytest.raises(ParameterError, match="derivatives"):
        MultipleShootingOptions(derivatives="finite_differences")
    with pytest.raises(ParameterError, match="derivatives"):
        OrthogonalCollocationOptions(derivatives="vectorized")
    with pytest.raises(ParameterError, match="snopt_major_step_limit"):
        SolverOptions(snopt_major_step_limit=0.0)
    with pytest.raises(ParameterError, match="substeps"):
        SingleShootingOptions(substeps=0)
    with pytest.raises(ParameterError, match="max_iterations"):
        SolverOptions(max_iterations=0)


@pytest.mark.parametrize("make, match", [
    (lambda: SolverOptions(feasibility_tolerance=float("inf")), "feasibility_tolerance"),
    (lambda: SolverOptions(optimality_tolerance=float("nan")), "optimality_tolerance"),
    (lambda: SolverOptions(max_iterations="100"), "max_iterations"),
    (lambda: SolverOptions(hessian="dense"), "hessian"),
    (lambda: SolverOptions(time_limit_s=-1.0), "time_limit_s"),
    (lambda: SolverOptions(replay_tolerance=0.5, replay_failure=0.1), "replay_failure"),
    (lambda: SolverOptions(count_iterations="yes"), "count_iterations"),
    (lambda: MultipleShootingOptions(substeps=2.7), "substeps"),
    (lambda: SingleShootingOptions(substeps="4"), "substeps"),
    (lambda: OrthogonalCollocationOptions(degree="3"), "degree"),
    (lambda: CollocationOptions(solver="ipopt"), "SolverOptions\\(solver='ipopt'\\)"),
    (lambda: MultipleShootingOptions(solver="snopt"), "MultipleShootingOptions.solver"),
    (lambda: CollocationOptions(midpoint_input=True, derivatives="drake"), "midpoint"),
])
def test_wrong_values_and_types_raise_typed_errors_naming_the_field(make, match):
    with pytest.raises(ParameterError, match=match):
        make()


def test_hessian_is_chosen_by_size():
    auto = SolverOptions()
    assert auto.full_hessian(FULL_HESSIAN_MAX_VARIABLES)
    assert not auto.full_hessian(FULL_HESSIAN_MAX_VARIABLES + 1)
    assert SolverOptions(hessian="full").full_hessian(10**4)
    assert not SolverOptions(hessian="limited").full_hessian(10)
