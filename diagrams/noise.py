"""Seeded Gaussian noise sources: piecewise-constant draws of N(0, Sigma), from C++ systems only.

A ``RandomSource`` (standard normal, held for ``interval`` seconds) feeds a
``MatrixGain`` G with G G^T = Sigma (the symmetric square root, so that a singular
Sigma, e.g. process noise on the velocities only, is fine). The draws are fixed by the
seed given to ``diagram.SetRandomContext`` (the Monte-Carlo runner passes one per
sample): two diagrams that add their sources in the same order draw the same noise for
the same seed.
"""

from __future__ import annotations

import numpy as np
from pydrake.common import RandomDistribution
from pydrake.systems.framework import DiagramBuilder, System
from pydrake.systems.primitives import MatrixGain, RandomSource

from systems.errors import MatrixConditionError
from systems.validation import positive_real


def square_root(covariance) -> np.ndarray:
    """The symmetric G >= 0 with G G^T = covariance (eigenvalues clipped at 0 when tiny).

    Raises
    ------
    MatrixConditionError
        A clearly negative eigenvalue (not a covariance).
    """
    covariance = np.asarray(covariance, dtype=float)
    values, vectors = np.linalg.eigh(0.5 * (covariance + covariance.T))
    scale = max(1.0, float(np.max(np.abs(values)))) if values.size else 1.0
    if values.size and values[0] < -1e-12 * scale:
        raise MatrixConditionError(f"a noise covariance must be positive semidefinite; its "
                                   f"smallest eigenvalue is {values[0]:.3g}")
    return (vectors * np.sqrt(np.maximum(values, 0.0))) @ vectors.T


def add_gaussian_noise(builder: DiagramBuilder, covariance, interval: float,
                       name: str) -> System:
    """Add a source of N(0, covariance) held on intervals of ``interval`` s; its port 0 is it.

    Parameters
    ----------
    builder : DiagramBuilder
    covariance : array_like (d, d)
        Covariance of each held draw (for white noise of PSD Phi held on delta: Phi / delta).
    interval : float
        Seconds between draws.
    name : str
        The name of the gain (the output); the source is ``name + "_normal"``.
    """
    interval = positive_real(interval, f"{name} interval")
    G = square_root(covariance)
    normal = builder.AddSystem(RandomSource(RandomDistribution.kGaussian, G.shape[0], interval))
    normal.set_name(f"{name}_normal")
    gain = builder.AddSystem(MatrixGain(G))
    gain.set_name(name)
    builder.Connect(normal.get_output_port(0), gain.get_input_port(0))
    return gain
