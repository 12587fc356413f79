"""Certified regions of attraction of the LQR tracker by sums of squares.

``certify_goal_region(plant, tracker)`` certifies the largest stage-1 sublevel set
{(x - x_f)' S (x - x_f) <= rho} at the goal; ``certify_funnel(plant, tracker, goal)``
a funnel {(x - x_ref(t))' S(t) (x - x_ref(t)) <= rho(t)} along the reference that ends in
it. Both certify the saturated law, bound every non-polynomial term by a Taylor
polynomial with a certified remainder (at the goal, of the field multiplied through by its
common denominator where it has one), and report the solver status, the Gram margin and a
sampled margin; nothing unverified is reported as certified.
"""

from systems.certificates.funnel import FunnelCertificate, certify_funnel
from systems.certificates.goal_region import (
    METHOD,
    METHOD_CLEARED,
    GoalRegionCertificate,
    certify_goal_region,
    certify_stage1_region,
)
from systems.certificates.options import CertificateOptions

__all__ = ["METHOD", "METHOD_CLEARED", "CertificateOptions", "FunnelCertificate",
           "GoalRegionCertificate", "certify_funnel", "certify_goal_region",
           "certify_stage1_region"]
