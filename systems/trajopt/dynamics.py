r"""f(x, u) and its exact Jacobian at many points at once, for the transcriptions' constraints.

:class:`DynamicsDerivatives` evaluates, for K points (x_k, u_k) given as
(n, K) and (m, K) arrays,

.. math::

    F = [f(x_k, u_k)]_k \in \mathbb{R}^{n \times K},\qquad
    A_k = \frac{\partial f}{\partial x}(x_k, u_k),\qquad
    B_k = \frac{\partial f}{\partial u}(x_k, u_k).

By default (``"compiled"``) from code generated from the plant's symbolic form
(:mod:`systems.trajopt.codegen`) and compiled by numba
(:mod:`systems.trajopt.compiled_dynamics`, which also gives the shooting
methods their RK4 flow and sensitivities); ``"generated"`` runs the same text
as numpy operations over all points; where the symbolic form has a node the
generator does not translate, forward-mode jets through the plant's numpy
vector field (:class:`~systems.trajopt.forward_jet.ForwardJet`). A numeric-route plant
(a MultibodyPlant evaluated by Drake) always takes ``"numeric"``: Drake's AutoDiffXd at
each point (:mod:`systems.trajopt.numeric_dynamics`). All are exact;
the tests check them against each other and against ``Plant.jacobians``.
"""

from __future__ import annotations

import logging
import weakref

import numpy as np

from systems.plants.plant import Plant
from systems.trajopt.codegen import UnsupportedExpressionError, compile_source, generate_source
from systems.trajopt.compiled_dynamics import CompiledDynamics
from systems.trajopt.forward_jet import ForwardJet
from systems.trajopt.numeric_dynamics import NumericDynamics

_log = logging.getLogger(__name__)

DERIVATIVE_SOURCES = ("compiled", "generated", "forward_jet", "numeric")


class DynamicsDerivatives:
    """F (n, K), A (K, n, n), B (K, n, m) of a plant at K points; see the module docstring.

    Attributes
    ----------
    source : str
        ``"compiled"``, ``"generated"`` or ``"forward_jet"`` (what was asked for, or what
        it fell back to: compiled -> generated when numba fails, -> jets when the
        generator cannot translate the plant); ``"numeric"`` for a numeric-route plant.
    compiled : CompiledDynamics or NumericDynamics or None
        The numba kernels (source ``"compiled"``), or Drake's evaluation (``"numeric"``).
    mask : (n, n + m) bool
        Entries of [A B] that may be nonzero (structural; all True for jets).
    """

    def __init__(self, plant: Plant, source: str = "compiled"):
        if source not in DERIVATIVE_SOURCES:
            raise ValueError(f"DynamicsDerivatives: source must be one of {DERIVATIVE_SOURCES}, "
                             f"got {source!r}")
        self.plant = plant
        self.n, self.m = plant.n, plant.m
        self._generated = None
        self.compiled = None
        if plant.route == "numeric":
            self.compiled, self.mask, self.source = (NumericDynamics(plant),
                                                     plant.numeric_field.mask(), "numeric")
            return
        if source == "numeric":
            raise ValueError(f"DynamicsDerivatives: source 'numeric' is for numeric-route "
                             f"plants; {plant.name} is symbolic")
        if source in ("compiled", "generated"):
            try:
                x_vars, u_vars, f_exprs = plant.symbolic_dynamics
                text, self.mask = generate_source(x_vars, u_vars, f_exprs)
            except UnsupportedExpressionError as error:
                _log.info("%s: %s", plant.name, error)
                source = "forward_jet"
        if source == "compiled":
            source = self._compile(text)
        if source == "generated":  # asked for, or numba could not compile the text
            self._generated = compile_source(text)
        if source == "forward_jet":
            self.mask = np.ones((self.n, self.n + self.m), dtype=bool)
        self.source = source

    def _compile(self, text: str) -> str:
        try:
            self.compiled = CompiledDynamics(text, self.n, self.m, self.plant.name)
        except Exception as error:  # numba's errors have no common base; numpy path is exact
            _log.warning("%s: numba could not compile the dynamics (%s: %s); using the numpy "
                         "form", self.plant.name, type(error).__name__, error)
            return "generated"
        return "compiled"

    def __call__(self, X: np.ndarray, U: np.ndarray):
        """(F, A, B) at the columns of X (n, K) and U (m, K)."""
        K = X.shape[1]
        if self.compiled is not None:
            F, J = self.compiled.evaluate(X, U)
        elif self._generated is not None:
            F = np.empty((self.n, K))
            J = np.zeros((self.n, self.n + self.m, K))
            self._generated(X, U, F, J)
            J = np.moveaxis(J, 2, 0)
        else:
            F, J = self._jets(X, U)
        return F, J[:, :, :self.n], J[:, :, self.n:]

    def _jets(self, X: np.ndarray, U: np.ndarray):
        K, d = X.shape[1], self.n + self.m
        eye = np.eye(d)
        x = np.array([ForwardJet(X[i], np.tile(eye[i], (K, 1))) for i in range(self.n)],
                     dtype=object)
        u = np.array([ForwardJet(U[j], np.tile(eye[self.n + j], (K, 1)))
                      for j in range(self.m)], dtype=object)
        with np.errstate(invalid="ignore"):
            out = self.plant.vector_field(x, u)
        F, J = np.empty((self.n, K)), np.zeros((K, self.n, d))
        for i, value in enumerate(out):
            if isinstance(value, ForwardJet):
                F[i], J[:, i, :] = value.value, value.gradient
            else:
                F[i] = value  # a constant component
        return F, J


_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def dynamics_derivatives(plant: Plant, source: str = "compiled") -> DynamicsDerivatives:
    """The evaluator of ``plant``, built once per plant object and source."""
    per_plant = _CACHE.setdefault(plant, {})
    if source not in per_plant:
        per_plant[source] = DynamicsDerivatives(plant, source)
    return per_plant[source]
