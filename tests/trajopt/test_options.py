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
        OrthogonalCollocationOptions(derivatives="numeric")
    with pytest.raises(ParameterError, match="snopt_major_step_limit"):
        SolverOptions(snopt_major_step_limit=0.0)
    with pytest.raises(ParameterError, match="substeps"):
        SingleShootingOptions(substeps=0)
    with pytest.raises(ParameterError, match="max_iterations"):
        SolverOptions(max_iterations=0)
