"""Closed-loop assembly (DiagramBuilder) and Monte-Carlo simulation."""
