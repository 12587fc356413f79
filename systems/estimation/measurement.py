"""The noise model of output feedback: what is measured, with which noise, and the process noise.

The plant with noise is

.. math::

    \\dot x = f(x, u) + w, \\qquad y = C x + v,

with w entering like the bounded disturbance (the ``"w"`` port of
``Plant.disturbed_drake_system()``, one component per state) and two kinds of
measurement:

- continuous (``sample_period=None``): v is white noise of power spectral
  density V (units of y^2 s), and w white noise of density W (units of
  x^2 / s): E[w(t) w(s)^T] = W delta(t - s). The Kalman-Bucy filter applies.
- sampled (``sample_period=T_s``): y_k = C x(t_k) + v_k at t_k = t0 + k T_s,
  v_k ~ N(0, V) independent (units of y^2); w is still continuous white noise
  of density W between the samples. The continuous-discrete Kalman filter
  applies.

Simulated white noise is piecewise constant: on intervals of length delta
(``ProcessNoise.interval`` for w, ``MeasurementModel.noise_interval`` for a
continuous v) the source holds a draw of N(0, W / delta) (resp. V / delta),
whose integral over an interval has the covariance W delta of the continuous
process (exact covariance of the integrated noise; its correlation inside
an interval is the O(delta) approximation).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.symbolic import Expression, MakeVectorVariable
from pydrake.systems.framework import System
from pydrake.systems.primitives import MatrixGain, SymbolicVectorSystem

from systems.errors import DimensionError, ParameterError, ParameterTypeError
from systems.plants.plant import Plant
from systems.trajopt.forward_jet import ForwardJet
from systems.validation import finite_array, instance_of, positive_integer, positive_real
from systems.weights import validated_positive_definite, validated_positive_semidefinite

DEFAULT_NOISE_INTERVAL = 0.005
"""Hold interval delta of simulated white noise, in seconds."""

DEFAULT_MEASURED_STATES: dict[str, tuple[str, ...]] = {
    "pendulum": ("theta",),
    "cartpole": ("p", "theta"),
    "double_integrator_drag": ("px", "py"),
}
"""The partial measurement of the plants whose state names say what is a position: the
pendulum's angle, the cart-pole's two positions (other plants: :func:`position_states`)."""


@dataclass(frozen=True, eq=False)
class MeasurementModel:
    """y = C x + v (or y = h(x) + v), continuous or sampled (module docstring).

    Attributes
    ----------
    C : ndarray (p, n) or None
        Output matrix; every row must be nonzero. None for a nonlinear h.
    V : ndarray (p, p)
        Symmetric positive definite: the PSD of v (continuous, y^2 s) or the
        covariance of each v_k (sampled, y^2).
    sample_period : float or None
        T_s in seconds; None for a continuous measurement.
    noise_interval : float
        Hold interval delta of the simulated continuous v (ignored when sampled).
    output_names : tuple of str
        One name per row of C.
    output_function : callable or None
        h(x) written with numpy operations (as a plant's f: it must accept object arrays of
        symbolic Expressions), a module-level function so that it pickles; None: h = C x.
    function_states : int
        n of a nonlinear h (0 for a linear model).
    """

    C: np.ndarray | None
    V: np.ndarray
    sample_period: float | None = None
    noise_interval: float = DEFAULT_NOISE_INTERVAL
    output_names: tuple[str, ...] = ()
    output_function: Callable | None = None
    function_states: int = 0

    def __post_init__(self):
        set_ = object.__setattr__
        if self.output_function is None:
            C = finite_array(self.C, "MeasurementModel.C", (None, None),
                             fix="give C as a (p, n) matrix, one row per measured output")
            if C.shape[0] == 0 or np.any(np.all(C == 0, axis=1)):
                raise ParameterError("MeasurementModel.C has a zero row (or none): every "
                                     "output must measure something; drop the row")
            set_(self, "C", C)
            p = C.shape[0]
        else:
            if self.C is not None or not callable(self.output_function):
                raise ParameterTypeError("MeasurementModel: give either C or a callable "
                                         "output_function h (MeasurementModel.from_function)")
            set_(self, "function_states", positive_integer(
                self.function_states, "MeasurementModel.function_states"))
            p = self._expressions().size
        set_(self, "V", validated_positive_definite(self.V, p, "MeasurementModel.V"))
        if self.sample_period is not None:
            set_(self, "sample_period", positive_real(
                self.sample_period, "MeasurementModel.sample_period",
                fix="give T_s in seconds, or None for a continuous measurement"))
        set_(self, "noise_interval", positive_real(self.noise_interval,
                                                   "MeasurementModel.noise_interval"))
        names = tuple(self.output_names) or tuple(f"y{i}" for i in range(p))
        if len(names) != p:
            raise DimensionError(f"MeasurementModel.output_names has {len(names)} names for "
                                 f"{p} outputs; give one per row of C")
        set_(self, "output_names", names)

    @classmethod
    def from_function(cls, h: Callable, num_states: int, V, sample_period: float | None = None,
                      noise_interval: float = DEFAULT_NOISE_INTERVAL,
                      output_names: Sequence[str] = ()) -> MeasurementModel:
        """y = h(x) + v with a nonlinear h (numpy operations; a module-level function).

        Raises
        ------
        ParameterError, ParameterTypeError
            h does not evaluate on symbolic states, or V does not match its outputs.
        """
        return cls(None, V, sample_period, noise_interval, tuple(output_names), h,
                   num_states)

    def _expressions(self) -> np.ndarray:
        n = self.function_states
        x = np.array([Expression(v) for v in MakeVectorVariable(n, "x")], dtype=object)
        try:
            with np.errstate(invalid="ignore"):  # numpy's flags after a ufunc on Expressions
                values = np.array(self.output_function(x), dtype=object).reshape(-1)
        except Exception as error:  # a user's function: report what it raised, with the fix
            raise ParameterError(f"MeasurementModel: output_function failed on symbolic "
                                 f"states ({type(error).__name__}: {error}); write h with "
                                 "numpy operations, as a plant's f") from error
        if values.size == 0:
            raise ParameterError("MeasurementModel: output_function returned no output")
        return values

    @property
    def linear(self) -> bool:
        """True for y = C x + v."""
        return self.output_function is None

    @property
    def num_outputs(self) -> int:
        """p, the number of measured outputs."""
        return int(self.V.shape[0])

    @property
    def num_states(self) -> int:
        """n, the columns of C (or the states h takes)."""
        return int(self.C.shape[1]) if self.linear else int(self.function_states)

    @property
    def sampled(self) -> bool:
        """True when y is sampled every ``sample_period``."""
        return self.sample_period is not None

    def check_plant(self, plant: Plant) -> None:
        """DimensionError unless C has one column per state of ``plant``."""
        instance_of(plant, "plant", Plant)
        if self.num_states != plant.n:
            raise DimensionError(f"MeasurementModel.C has {self.num_states} columns; "
                                 f"{plant.name} has n = {plant.n} states")

    def simulated_covariance(self) -> np.ndarray:
        """Covariance of one held draw of v: V / delta (continuous) or V (sampled)."""
        return self.V.copy() if self.sampled else self.V / self.noise_interval

    def output(self, x) -> np.ndarray:
        """h(x) (C x when linear) at one state."""
        x = np.asarray(x, dtype=float).reshape(-1)
        if self.linear:
            return self.C @ x
        return np.asarray(self.output_function(x), dtype=float).reshape(-1)

    def jacobians(self, X) -> np.ndarray:
        """dh/dx at the columns of X (n, K): (K, p, n) (C repeated when linear), exactly by
        forward-mode derivatives."""
        X = np.asarray(X, dtype=float).reshape(self.num_states, -1)
        K, n = X.shape[1], self.num_states
        if self.linear:
            return np.repeat(self.C[None], K, axis=0)
        eye = np.eye(n)
        jets = np.array([ForwardJet(X[i], np.tile(eye[i], (K, 1))) for i in range(n)],
                        dtype=object)
        with np.errstate(invalid="ignore"):  # as systems.trajopt.dynamics: jets through ufuncs
            out = np.array(self.output_function(jets), dtype=object).reshape(-1)
        J = np.zeros((K, out.size, n))
        for i, value in enumerate(out):
            if isinstance(value, ForwardJet):
                J[:, i, :] = value.gradient
        return J

    def jacobian(self, x) -> np.ndarray:
        """dh/dx at one state, (p, n)."""
        return self.jacobians(np.asarray(x, dtype=float).reshape(-1, 1))[0]

    def drake_system(self) -> System:
        """y = h(x) as a Drake system (MatrixGain(C) when linear): input x, output y.

        A nonlinear h is a SymbolicVectorSystem with one idle state z' = 0 (Drake 1.58's
        SymbolicVectorSystem cannot be simulated without a state); y does not depend on it.
        """
        if self.linear:
            return MatrixGain(self.C)
        variables = MakeVectorVariable(self.function_states, "x")
        x = np.array([Expression(v) for v in variables], dtype=object)
        with np.errstate(invalid="ignore"):
            output = np.array(self.output_function(x), dtype=object).reshape(-1)
        idle = MakeVectorVariable(1, "idle")
        return SymbolicVectorSystem(state=idle, input=variables, dynamics=[Expression(0.0)],
                                    output=[e if isinstance(e, Expression) else Expression(e)
                                            for e in output])


@dataclass(frozen=True, eq=False)
class ProcessNoise:
    """w, continuous white noise of PSD W entering as x' = f(x, u) + w.

    Attributes
    ----------
    W : ndarray (n, n)
        Symmetric positive semidefinite, units of x^2 / s.
    interval : float
        Hold interval delta of the simulated w, in seconds.
    """

    W: np.ndarray
    interval: float = DEFAULT_NOISE_INTERVAL

    def __post_init__(self):
        W = np.asarray(finite_array(self.W, "ProcessNoise.W", (None, None)))
        object.__setattr__(self, "W", validated_positive_semidefinite(
            W, W.shape[0], "ProcessNoise.W"))
        object.__setattr__(self, "interval", positive_real(self.interval,
                                                           "ProcessNoise.interval"))

    @property
    def num_states(self) -> int:
        """n, the size of W."""
        return int(self.W.shape[0])

    def simulated_covariance(self) -> np.ndarray:
        """Covariance of one held draw of w: W / delta."""
        return self.W / self.interval


def measure_states(plant: Plant, names: Sequence[str], V, sample_period: float | None = None,
                   noise_interval: float = DEFAULT_NOISE_INTERVAL) -> MeasurementModel:
    """The measurement of the named states of ``plant`` (C = rows of the identity).

    Parameters
    ----------
    plant : Plant
    names : sequence of str
        State names, e.g. ``("theta",)`` for the pendulum's angle.
    V : array_like (p, p), or a float for V = v I
    sample_period, noise_interval : float
        See :class:`MeasurementModel`.

    Raises
    ------
    ParameterError
        A name that is not one of the plant's states (the message lists them).
    """
    instance_of(plant, "measure_states plant", Plant)
    names = tuple(names)
    unknown = [name for name in names if name not in plant.state_names]
    if unknown or not names:
        raise ParameterError(f"measure_states: {unknown or 'no names'} are not states of "
                             f"{plant.name}; choose from {plant.state_names}")
    C = np.zeros((len(names), plant.n))
    for row, name in enumerate(names):
        C[row, plant.state_names.index(name)] = 1.0
    V = np.asarray(V, dtype=float)
    if V.ndim == 0:
        V = float(V) * np.eye(len(names))
    return MeasurementModel(C, V, sample_period, noise_interval, output_names=names)


def position_states(plant: Plant) -> tuple[str, ...]:
    """The plant's partial measurement: :data:`DEFAULT_MEASURED_STATES` by name, else the first
    half of the states (the configuration of a mechanical plant ordered (q, v)).

    Raises
    ------
    ParameterError
        For a plant with an odd number of states and no entry in the table.
    """
    instance_of(plant, "position_states plant", Plant)
    if plant.name in DEFAULT_MEASURED_STATES:
        return DEFAULT_MEASURED_STATES[plant.name]
    if plant.n % 2:
        raise ParameterError(f"position_states: {plant.name} has n = {plant.n} states, not a "
                             "(q, v) pair; name the measured states with measure_states")
    return tuple(plant.state_names[: plant.n // 2])
