"""Fixtures of the LQR tests: a double integrator and a pendulum swing-up reference.

The reference is built here with Drake's DirectCollocation directly, so these
tests do not depend on the trajectory-optimization package beyond Reference.
"""

import numpy as np
import pytest
from pydrake.planning import DirectCollocation
from pydrake.solvers import Solve
from pydrake.trajectories import PiecewisePolynomial

from systems.box import Box
from systems.plants import Pendulum, Plant
from systems.trajopt.reference import Reference


def make_double_integrator() -> Plant:
    """q'' = u: the textbook LQR check (K = [1, sqrt(3)] for Q = I, R = 1)."""
    return Plant("double_integrator", lambda x, u: [x[1], u[0]], ("q", "v"), ("u",),
                 Box([-np.inf], [np.inf]))


def collocated_swing_up(plant: Pendulum, knots: int = 21) -> Reference:
    """Minimum-effort swing-up (0, 0) -> (pi, 0), |u| <= 5, u(t_f) = 0, by Hermite-Simpson."""
    system = plant.drake_system()
    dircol = DirectCollocation(system, system.CreateDefaultContext(), knots, 0.05, 0.25)
    prog = dircol.prog()
    dircol.AddEqualTimeIntervalsConstraints()
    u = dircol.input()
    dircol.AddConstraintToAllKnotPoints(u[0] <= 5.0)
    dircol.AddConstraintToAllKnotPoints(-5.0 <= u[0])
    prog.AddBoundingBoxConstraint([0.0, 0.0], [0.0, 0.0], dircol.initial_state())
    prog.AddBoundingBoxConstraint([np.pi, 0.0], [np.pi, 0.0], dircol.final_state())
    prog.AddBoundingBoxConstraint(0.0, 0.0, dircol.input(knots - 1))
    dircol.AddRunningCost(u[0] ** 2)
    dircol.AddFinalCost(dircol.time()[0])
    guess = PiecewisePolynomial.FirstOrderHold([0.0, 2.0], np.array([[0.0, np.pi], [0.0, 0.0]]))
    dircol.SetInitialTrajectory(PiecewisePolynomial(), guess)
    result = Solve(prog)
    assert result.is_success()
    times = dircol.GetSampleTimes(result)
    states = dircol.GetStateSamples(result)
    inputs = dircol.GetInputSamples(result)
    derivatives = np.column_stack([plant.f(states[:, k], inputs[:, k]) for k in range(knots)])
    return Reference(times, states, derivatives, inputs, input_interpolation="foh",
                     method="test_collocation", goal=np.array([np.pi, 0.0]))


@pytest.fixture(scope="session")
def double_integrator():
    return make_double_integrator()


@pytest.fixture(scope="session")
def pendulum():
    return Pendulum()


@pytest.fixture(scope="session")
def swing_up(pendulum):
    return collocated_swing_up(pendulum)
