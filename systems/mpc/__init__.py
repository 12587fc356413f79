"""Model-predictive tracking along a reference: a QP with hard input bounds at every sample.

``design_mpc(plant, tracker, MpcOptions(sample_period, horizon))`` samples the
linearization along a two-stage tracker's reference (:class:`MpcDesign`, plain data);
``MpcController(design)`` is the Drake LeafSystem that solves the QP of
:class:`TrackingQp` every sample and holds its first input, falling back to the
tracker's law when a solve fails.
"""

from systems.mpc.controller import LOG_FIELDS, MpcController
from systems.mpc.design import MpcDesign, design_mpc, zero_order_hold
from systems.mpc.options import SOLVERS, MpcOptions
from systems.mpc.qp import QpStep, TrackingQp

__all__ = [
    "LOG_FIELDS",
    "SOLVERS",
    "MpcController",
    "MpcDesign",
    "MpcOptions",
    "QpStep",
    "TrackingQp",
    "design_mpc",
    "zero_order_hold",
]
