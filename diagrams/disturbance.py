"""Bounded disturbance sources |w_i| <= W_i for the abstraction closed loops (paper eq. 4.0.1).

Both kinds are piecewise constant over ``hold_interval`` and built only from
C++ Drake systems (no Python callback per step); their draws are fixed by the
seed given to ``diagram.SetRandomContext`` (the Monte-Carlo runner passes one
per sample):

- ``"uniform"``: each component uniform in [-W_i, W_i] (RandomSource uniform on
  [0, 1], then the AffineSystem w = 2 W r - W);
- ``"vertex"``: a corner of the box, each component +-W_i with probability 1/2,
  redrawn every interval (the bang-bang worst case a growth bound must cover):
  w = sat_{[-W, W]}(K (2 W r - W)) with K = 1e12, so |w_i| = W_i except on an
  event of probability 1e-12.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common import RandomDistribution
from pydrake.systems.framework import DiagramBuilder, System
from pydrake.systems.primitives import AffineSystem, RandomSource, Saturation

from systems.errors import ParameterError
from systems.validation import finite_array, one_of, positive_real

DISTURBANCE_KINDS = ("uniform", "vertex")
_VERTEX_GAIN = 1e12


@dataclass(frozen=True, eq=False)
class BoundedDisturbance:
    """w piecewise constant on intervals of ``hold_interval``, |w_i| <= bound_i.

    Attributes
    ----------
    bound : ndarray (n,)
        W, >= 0 (a zero component is no disturbance there).
    hold_interval : float
        Use the sampling time tau: w then changes when the controller samples.
    kind : str
        "uniform" or "vertex" (module docstring).
    """

    bound: np.ndarray
    hold_interval: float
    kind: str = "uniform"

    def __post_init__(self):
        bound = finite_array(self.bound, "BoundedDisturbance.bound", (None,))
        if np.any(bound < 0):
            raise ParameterError(f"BoundedDisturbance.bound must be >= 0, got {bound.tolist()}")
        object.__setattr__(self, "bound", bound)
        object.__setattr__(self, "hold_interval", positive_real(
            self.hold_interval, "BoundedDisturbance.hold_interval",
            fix="use the controller's sampling time tau"))
        one_of(self.kind, "BoundedDisturbance.kind", DISTURBANCE_KINDS)

    def add_to(self, builder: DiagramBuilder) -> System:
        """Add the source to ``builder``; its output port 0 is w."""
        n = self.bound.size
        uniform = builder.AddSystem(RandomSource(RandomDistribution.kUniform, n,
                                                 self.hold_interval))
        uniform.set_name("uniform_0_1")
        gain = 1.0 if self.kind == "uniform" else _VERTEX_GAIN
        affine = builder.AddSystem(AffineSystem(D=np.diag(2.0 * gain * self.bound),
                                                y0=-gain * self.bound))
        builder.Connect(uniform.get_output_port(0), affine.get_input_port(0))
        if self.kind == "uniform":
            affine.set_name("disturbance")
            return affine
        affine.set_name("vertex_gain")
        clip = builder.AddSystem(Saturation(-self.bound, self.bound))
        clip.set_name("disturbance")
        builder.Connect(affine.get_output_port(0), clip.get_input_port(0))
        return clip
