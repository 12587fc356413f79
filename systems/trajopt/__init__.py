"""Trajectory optimization (chapter 2): problems, methods, and the Reference they return."""

from systems.trajopt.reference import Reference

__all__ = ["Reference"]
