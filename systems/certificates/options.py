"""Options of the certificates: frozen and validated."""

from __future__ import annotations

from dataclasses import dataclass

from systems.certificates.law_pieces import SATURATION_MODES
from systems.certificates.level_set_program import SOLVERS
from systems.validation import one_of, positive_integer, positive_real


@dataclass(frozen=True)
class CertificateOptions:
    """Options of :func:`certify_goal_region` and :func:`certify_funnel`.

    Attributes
    ----------
    saturation : {"piecewise", "restrict"}
        How input saturation is certified (systems/certificates/law_pieces.py).
    solver : {"clarabel", "scs", "csdp"}
        The SDP solver.
    relative_tolerance : float
        The line search on rho stops when hi / lo - 1 is below this.
    max_programs : int
        Most SDPs of one line search.
    check_samples : int
        Points of the sampled check inside and on each certified level set.
    knots : int
        Funnel: the sampled times t_0 < ... < t_N = t_f (N + 1 of them, uniform).
    between_samples : int
        Funnel: sampled times inside each segment for the check between knots.
    seed : int
        Seed of the sampled checks' numpy Generator.
    """

    saturation: str = "restrict"
    solver: str = "clarabel"
    relative_tolerance: float = 0.02
    max_programs: int = 16
    check_samples: int = 2000
    knots: int = 20
    between_samples: int = 4
    seed: int = 0

    def __post_init__(self):
        name = "CertificateOptions"
        one_of(self.saturation, f"{name}.saturation", SATURATION_MODES)
        one_of(self.solver, f"{name}.solver", tuple(SOLVERS))
        set_ = object.__setattr__
        set_(self, "relative_tolerance",
             positive_real(self.relative_tolerance, f"{name}.relative_tolerance"))
        for field in ("max_programs", "check_samples", "knots", "between_samples"):
            set_(self, field, positive_integer(getattr(self, field), f"{name}.{field}"))
        set_(self, "seed", int(self.seed))
