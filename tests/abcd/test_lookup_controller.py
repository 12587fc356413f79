"""The Drake LeafSystem: samples every tau, holds the input, flags or raises outside."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from systems.abcd import Controller, LookupController, LookupControllerOptions, solve_reach
from systems.box import Box
from systems.errors import IdentityMismatchError, OutsideDomainError, ParameterError
from systems.plants.plant import Plant


def _controller(line_abstraction):
    target = np.zeros(11, dtype=bool)
    target[[9, 10]] = True
    return Controller.from_synthesis(line_abstraction, solve_reach(line_abstraction, target))


def _run(controller, x, options, t_end):
    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantVectorSource(np.array([x])))
    lookup = builder.AddSystem(LookupController(controller, options))
    builder.Connect(source.get_output_port(0), lookup.get_input_port(0))
    u_log = LogVectorOutput(lookup.GetOutputPort("u"), builder, publish_period=0.01)
    s_log = LogVectorOutput(lookup.GetOutputPort("status"), builder, publish_period=0.01)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(t_end)
    context = simulator.get_context()
    return u_log.FindLog(context), s_log.FindLog(context)


def test_samples_quantizes_and_holds(line_abstraction):
    c = _controller(line_abstraction)
    u, status = _run(c, 0.31, LookupControllerOptions(), 0.3)
    np.testing.assert_array_equal(u.data()[0], np.ones(u.data().shape[1]))
    np.testing.assert_array_equal(status.data()[0], 0.0)


def test_outside_flags_and_holds_or_raises(line_abstraction):
    c = _controller(line_abstraction)
    options = LookupControllerOptions(on_outside="hold", initial_input=np.array([-1.0]))
    u, status = _run(c, 5.0, options, 0.2)
    assert np.all(status.data()[0] == -1.0)
    assert np.all(u.data()[0] == -1.0)
    with pytest.raises(OutsideDomainError, match="outside the winning domain"):
        _run(c, 5.0, LookupControllerOptions(on_outside="raise"), 0.2)
    with pytest.raises(ParameterError):
        LookupControllerOptions(on_outside="ignore")


def test_binding_to_another_plant_is_refused(line_abstraction):
    c = _controller(line_abstraction)  # inputs -1, 0, 1
    weak = Plant("weak_line", lambda x, u: [u[0]], ("x",), ("u",), Box([-0.1], [0.1]))
    with pytest.raises(IdentityMismatchError, match="outside weak_line's input box"):
        LookupController(c, plant=weak)
    LookupController(c, plant=weak, allow_identity_mismatch=True)
    with pytest.raises(ParameterError, match="initial_input must not contain"):
        LookupControllerOptions(initial_input=np.array([np.nan]))
    with pytest.raises(ParameterError, match="on_outside must be one of"):
        LookupControllerOptions(on_outside="ignore")
