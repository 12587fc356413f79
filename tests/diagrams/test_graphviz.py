"""Diagram rendering writes the .dot text, and a PNG when Graphviz is installed."""

import pytest
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from diagrams.graphviz import dot_available, render_diagram
from systems.errors import ParameterError, ParameterTypeError
from systems.plants import Pendulum


def test_render_writes_dot_and_png_when_available(tmp_path):
    builder = DiagramBuilder()
    plant = builder.AddSystem(Pendulum().drake_system())
    source = builder.AddSystem(ConstantVectorSource([0.0]))
    builder.Connect(source.get_output_port(0), plant.get_input_port(0))
    out = render_diagram(builder.Build(), tmp_path / "loop")
    assert (tmp_path / "loop.dot").read_text().startswith("digraph")
    assert "pendulum" in (tmp_path / "loop.dot").read_text()
    assert out.suffix == (".png" if dot_available() else ".dot")
    assert out.stat().st_size > 0


def test_bad_arguments_raise_typed_errors(tmp_path):
    with pytest.raises(ParameterTypeError, match="render_diagram diagram"):
        render_diagram(Pendulum().drake_system(), tmp_path / "plant")
    builder = DiagramBuilder()
    builder.AddSystem(ConstantVectorSource([0.0]))
    diagram = builder.Build()
    with pytest.raises(ParameterError, match="render_diagram max_depth"):
        render_diagram(diagram, tmp_path / "d", max_depth=0)
    with pytest.raises(ParameterTypeError, match="render_diagram path"):
        render_diagram(diagram, None)
