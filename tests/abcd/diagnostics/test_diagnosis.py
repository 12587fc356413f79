"""Synthesis diagnostics: measured causes, the binding parameter, and the measured effect.

The cases are a double integrator x1' = x2, x2' = u in a tube around the
constant-velocity reference x1 = v t, x2 = v (u_ref = 0), each built to fail
one way: tau too small, a tube too narrow for the disturbance, node boxes too
far apart, an initial state off the tube. Each must name its parameter, and
changing it as proposed must win more.
"""

import logging
from dataclasses import replace

import numpy as np
import pytest

from systems.abcd import (
    AbstractionOptions,
    PlantAbstractionOptions,
    SynthesisOptions,
    UniformGrid,
    abstract_plant,
    solve_reach,
)
from systems.abcd.diagnostics.diagnosis import DiagnosticsOptions, diagnose_synthesis
from systems.abcd.diagnostics.measures import post_statistics, tube_connectivity
from systems.abcd.diagnostics.tuning import TuningProblem, measure_suggestion, tube_options_of
from systems.abcd.tube import TubeOptions, build_tube
from systems.box import Box
from systems.errors import DimensionError, ParameterError
from systems.plants import Plant
from systems.trajopt.reference import Reference

SPEED = 0.5
GOOD_TAU = 0.1


def double_integrator() -> Plant:
    return Plant(name="double_integrator", vector_field=lambda x, u: [x[1], u[0]],
                 state_names=("position", "velocity"), input_names=("force",),
                 input_box=Box([-1.0], [1.0]),
                 growth_bound=lambda u, box: np.array([[0.0, 1.0], [0.0, 0.0]]))


def line_reference(duration: float = 1.0) -> Reference:
    t = np.linspace(0.0, duration, 11)
    states = np.vstack([SPEED * t, np.full_like(t, SPEED)])
    derivatives = np.vstack([np.full_like(t, SPEED), 0.0 * t])
    return Reference(t, states, derivatives, np.zeros((1, t.size)), "zoh", goal=states[:, -1])


def tube_options(node_spacing=GOOD_TAU, radius=(5, 5)) -> TubeOptions:
    return TubeOptions(eta=[0.01, 0.01], radius_cells=list(radius), node_spacing=node_spacing)


def solve(tau=GOOD_TAU, w=None, options=None, inter=False):
    plant, reference = double_integrator(), line_reference()
    tube = build_tube(reference, options or tube_options())
    abstraction_options = PlantAbstractionOptions(
        AbstractionOptions(tau=tau, inter_sample=inter), disturbance_bound=w)
    inputs = UniformGrid.from_box(plant.input_box, [0.25])
    abstraction = abstract_plant(plant, tube.grid, inputs, abstraction_options,
                                 domain=tube.domain)
    result = solve_reach(abstraction, tube.goal, options=SynthesisOptions(
        input_cost=np.sum(abstraction.inputs**2, axis=1)))
    problem = TuningProblem.from_tube(plant, tube, reference, inputs, abstraction_options,
                                      tube.node_states[0])
    return abstraction, result, tube, reference, problem


def diagnose(abstraction, result, tube, reference, x0=None, w=None):
    x0 = tube.node_states[0] if x0 is None else x0
    return diagnose_synthesis(abstraction, result, initial_state=x0, tube=tube,
                              reference=reference, disturbance_bound=w)


@pytest.mark.slow
def test_a_good_design_has_no_binding_parameter():
    abstraction, result, tube, reference, _ = solve()
    d = diagnose(abstraction, result, tube, reference)
    assert d.initial.wins and not d.small and d.binding is None
    assert d.tube.connected and d.tube.reference_outside == 0.0
    assert "no parameter binds" in d.messages[-1]


def test_tau_too_small_names_tau_and_the_proposed_tau_wins(caplog):
    abstraction, result, tube, reference, problem = solve(tau=0.005)
    with caplog.at_level(logging.WARNING, logger="systems.abcd.diagnostics"):
        d = diagnose(abstraction, result, tube, reference)
    assert not d.initial.wins
    assert d.binding == "tau"
    tau = next(s for s in d.suggestions if s.binding)
    assert tau.current == (0.005,) and tau.proposed[0] > 0.005
    assert "tau" in caplog.text and "change tau" in caplog.text
    # the advance along the reference per step, a measured cause, is stated in cells
    assert d.tube.motion_cells[0] == pytest.approx(SPEED * 0.005 / 0.01)
    effect = measure_suggestion(problem, tau)
    assert effect.winning > result.num_winning and effect.initial_wins
    assert "measured" in d.with_measured([effect]).summary()


def test_a_tube_too_narrow_for_the_disturbance_names_its_width():
    w = np.array([0.0, 0.5])  # 2 W tau / eta = 10 cells in x2, the tube is 11 wide
    abstraction, result, tube, reference, problem = solve(w=w)
    d = diagnose(abstraction, result, tube, reference, w=w)
    assert d.binding == "radius_cells"
    widen = next(s for s in d.suggestions if s.binding)
    assert widen.proposed[1] > widen.current[1] == 5
    assert any("the disturbance alone adds" in line for line in d.messages)
    effect = measure_suggestion(problem, widen)
    assert effect.winning_fraction > d.winning_fraction


def test_node_boxes_too_far_apart_leave_gaps_that_bind_between_samples():
    sparse = tube_options(node_spacing=0.25)  # steps of 0.125 > 2 delta = 0.1
    connectivity = tube_connectivity(build_tube(line_reference(), sparse), GOOD_TAU,
                                     line_reference())
    assert not connectivity.connected and connectivity.gaps == 4
    assert connectivity.gap_ratio == pytest.approx(1.25)
    assert connectivity.reference_outside > 0  # independent: the dense reference leaves it
    abstraction, result, tube, reference, problem = solve(options=sparse, inter=True)
    d = diagnose(abstraction, result, tube, reference)
    assert d.binding == "node_spacing"
    spacing = next(s for s in d.suggestions if s.binding)
    assert spacing.proposed[0] <= 0.9 * 0.25 / 1.25
    effect = measure_suggestion(problem, spacing)
    assert effect.initial_wins and not d.initial.wins


def test_gaps_without_inter_sample_are_advice_not_binding():
    abstraction, result, tube, reference, _ = solve(options=tube_options(node_spacing=0.25))
    d = diagnose(abstraction, result, tube, reference)
    advice = [s for s in d.suggestions if s.parameter == "node_spacing"]
    assert advice and not advice[0].binding
    assert "also consider node_spacing" in "\n".join(d.messages)


def test_an_initial_state_off_the_tube_names_the_tube_width():
    abstraction, result, tube, reference, _ = solve()
    d = diagnose(abstraction, result, tube, reference, x0=np.array([0.0, 0.8]))
    assert not d.initial.in_domain and d.binding == "radius_cells"
    widen = d.suggestions[0]
    assert widen.proposed[1] >= np.ceil(0.3 / 0.01)


def test_post_statistics_of_the_line_abstraction_by_hand(line_abstraction):
    # Posts: u = +1 -> {k+1, k+2}, u = 0 -> {k-1, k, k+1}, u = -1 -> {k-2, k-1} (conftest).
    target = np.zeros(11, dtype=bool)
    target[[9, 10]] = True
    result = solve_reach(line_abstraction, target)
    assert result.num_winning == 11
    posts = post_statistics(line_abstraction, result)
    assert posts.over == "all cells" and posts.cells == 11
    assert posts.usable_fraction == pytest.approx(27 / 33)
    assert posts.self_loop_fraction == pytest.approx(9 / 27)  # the u = 0 posts
    assert posts.post_cells[0] == 2 and posts.displacement_cells[0] == 1.5
    assert posts.inflation[0] == pytest.approx(1.0)  # L = 0, no disturbance


def test_the_tube_options_are_recovered_from_the_tube():
    options = tube_options()
    tube = build_tube(line_reference(), options)
    recovered = tube_options_of(tube)
    again = build_tube(line_reference(), recovered)
    assert np.array_equal(again.domain, tube.domain) and np.array_equal(again.goal, tube.goal)


def test_bad_arguments_are_refused():
    abstraction, result, tube, reference, problem = solve()
    with pytest.raises(ParameterError, match="small_fraction"):
        DiagnosticsOptions(small_fraction=1.5)
    other = replace(result, winning=result.winning[:-1])
    with pytest.raises(DimensionError, match="result solved on this abstraction"):
        diagnose_synthesis(abstraction, other)
    with pytest.raises(DimensionError):
        diagnose_synthesis(abstraction, result, initial_state=[0.0, 0.0, 0.0])
    with pytest.raises(ParameterError, match="either reference and tube_options"):
        TuningProblem(problem.plant, problem.input_grid, problem.options)
    with pytest.raises(ParameterError, match="parameter"):
        problem.changed("mass", [1.0])
