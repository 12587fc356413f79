"""LQG tracking: the two-stage LQR tracker acting on the two-stage Kalman filter's estimate.

The law is the tracker's (systems/lqr/tracker.py) with x replaced by x̂,

.. math::

    u(t) = u_{ref}(t) - K(t) (\\hat x - x_{ref}(t)) - k_0(t) \\quad (t < t_f), \\qquad
    u(t) = u_f - K_\\infty (\\hat x - x_f) \\quad (t \\ge t_f),

saturated to the input box when the tracker saturates, and x̂ from
:func:`~systems.estimation.estimator.kalman_estimator_system` fed with the measurement y
and the applied u. By the separation principle (linear plant, Gaussian noise, no
saturation), the regulator and the filter are designed apart and the expected cost is
the full-state LQR's plus the estimation cost,
J = tr(S W) + tr(K^T R K P) per unit time at the goal (see :func:`stationary_costs`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder

from systems.errors import DimensionError, ParameterError
from systems.estimation.covariance import lyapunov
from systems.estimation.estimator import (
    ESTIMATE_PORT,
    INPUT_PORT,
    MEASUREMENT_PORT,
    kalman_estimator_system,
    raw_measurement_system,
)
from systems.estimation.kalman_design import (
    KalmanFilterDesign,
    KalmanFilterOptions,
    design_kalman_filter,
)
from systems.estimation.lqg_file import read_lqg_fields, write_lqg_fields
from systems.estimation.measurement import MeasurementModel, ProcessNoise
from systems.lqr.tracker import TwoStageTracker, TwoStageTrackerOptions, design_two_stage_tracker
from systems.lqr.tracker_file import ARRAYS as TRACKER_ARRAYS
from systems.lqr.tracker_file import SCALARS, TRAJECTORIES
from systems.plants.plant import Plant
from systems.trajopt.reference import Reference
from systems.validation import instance_of, one_of

ESTIMATORS = ("kalman", "raw")
"""What the tracker acts on: the Kalman estimate, or the raw measurement (the baseline)."""

ESTIMATED_ERROR_PORT = "estimated_tracking_error"


@dataclass(frozen=True, eq=False)
class LqgTracker:
    """The two-stage tracker and the two-stage Kalman filter, designed apart (separation).

    Attributes
    ----------
    tracker : TwoStageTracker
    kalman : KalmanFilterDesign
    """

    tracker: TwoStageTracker
    kalman: KalmanFilterDesign

    @property
    def measurement(self) -> MeasurementModel:
        """The filter's measurement model."""
        return self.kalman.measurement

    @property
    def process_noise(self) -> ProcessNoise:
        """The filter's process noise."""
        return self.kalman.process_noise

    def check_plant(self, plant: Plant, allow_identity_mismatch: bool = False) -> None:
        """The tracker's check (n, m, identity) and the measurement's (columns of C)."""
        self.tracker.check_plant(plant, allow_identity_mismatch)
        self.measurement.check_plant(plant)

    def controller_system(self, plant: Plant, estimator: str = "kalman") -> Diagram:
        """The output-feedback controller: input "y" (p); outputs "u" (m), "x_hat" (n) and
        "estimated_tracking_error" (x̂ - x_ref(t)).

        Parameters
        ----------
        plant : Plant
            The model inside the filter (the plant the design is for).
        estimator : str
            "kalman" (the LQG controller) or "raw" (the tracker fed
            x_ref + C^+ (y - C x_ref), the baseline without a filter).

        Raises
        ------
        DimensionError, IdentityMismatchError
            Another plant than the design's.
        """
        one_of(estimator, "LqgTracker.controller_system estimator", ESTIMATORS)
        self.check_plant(plant)
        if estimator == "raw" and not self.measurement.linear:
            raise ParameterError("LqgTracker.controller_system: the raw-measurement baseline "
                                 "needs a linear measurement y = C x + v; use 'kalman'")
        builder = DiagramBuilder()
        if estimator == "kalman":
            observer = builder.AddSystem(kalman_estimator_system(plant, self.kalman))
        else:
            observer = builder.AddSystem(raw_measurement_system(
                self.tracker.x_ref, self.tracker.x_f, self.measurement.C, plant.m))
        observer.set_name("estimator")
        law = builder.AddSystem(self.tracker.controller_system())
        law.set_name("tracker")
        builder.Connect(observer.GetOutputPort(ESTIMATE_PORT), law.GetInputPort("x"))
        builder.Connect(law.GetOutputPort("u"), observer.GetInputPort(INPUT_PORT))
        builder.ExportInput(observer.GetInputPort(MEASUREMENT_PORT), MEASUREMENT_PORT)
        builder.ExportOutput(law.GetOutputPort("u"), "u")
        builder.ExportOutput(observer.GetOutputPort(ESTIMATE_PORT), ESTIMATE_PORT)
        builder.ExportOutput(law.GetOutputPort("tracking_error"), ESTIMATED_ERROR_PORT)
        diagram = builder.Build()
        diagram.set_name(f"lqg_tracker_{estimator}")
        return diagram

    def save(self, path: str | Path) -> Path:
        """Write to ``.npz`` (systems/fileformat.py: kind "lqg_tracker", the plant's identity;
        the tracker's fields and the filter's, plain arrays, no pickle;
        systems/estimation/lqg_file.py). Returns the path written.

        Raises
        ------
        ParameterError
            A nonlinear measurement h (code, not data: keep the design in memory, or save
            its tracker), or a tracker without ``plant_identity``.
        """
        if not self.measurement.linear:
            raise ParameterError("LqgTracker.save: the measurement y = h(x) + v is a Python "
                                 "function, which a file does not hold; only a linear "
                                 "y = C x + v is saved (save the tracker alone instead)")
        tracker = {name: getattr(self.tracker, name)
                   for name in (*TRACKER_ARRAYS, *SCALARS, *TRAJECTORIES, "saturate")}
        k = self.kalman
        kalman = {name: getattr(k, name) for name in (
            "initial_estimate", "P0", "t0", "t_f", "x_f", "u_f", "A_f", "C_f", "steady_gain",
            "steady_covariance", "covariance_times", "covariances", "sample_times",
            "sample_gains", "gain_trajectory")}
        kalman.update(C=self.measurement.C, V=self.measurement.V,
                      sample_period=self.measurement.sample_period or 0.0,
                      noise_interval=self.measurement.noise_interval,
                      output_names=self.measurement.output_names, W=self.process_noise.W,
                      process_interval=self.process_noise.interval)
        return write_lqg_fields(path, tracker, kalman, self.tracker.plant_identity)

    @classmethod
    def load(cls, path: str | Path, plant: Plant | None = None,
             allow_identity_mismatch: bool = False) -> LqgTracker:
        """Read a file written by :meth:`save`, checking every field.

        Parameters
        ----------
        path : str or Path
        plant : Plant, optional
            Check that the design was made for it (:meth:`check_plant`).
        allow_identity_mismatch : bool
            Log, instead of raising, an identity that differs from ``plant``'s.

        Raises
        ------
        FileFormatError
            Not an LQG file, or a field that is missing, of the wrong shape or invalid.
        IdentityMismatchError, DimensionError
            ``plant`` is not the plant the design was made for.
        """
        tracker_fields, fields, identity = read_lqg_fields(path)
        measurement = MeasurementModel(fields.pop("C"), fields.pop("V"),
                                       fields.pop("sample_period"), fields.pop("noise_interval"),
                                       fields.pop("output_names"))
        noise = ProcessNoise(fields.pop("W"), fields.pop("process_interval"))
        loaded = cls(TwoStageTracker(**tracker_fields, plant_identity=identity),
                     KalmanFilterDesign(measurement=measurement, process_noise=noise, **fields))
        if plant is not None:
            loaded.check_plant(plant, allow_identity_mismatch)
        return loaded


def design_lqg_tracker(plant: Plant, reference: Reference, tracker_options: TwoStageTrackerOptions,
                       measurement: MeasurementModel, process_noise: ProcessNoise,
                       filter_options: KalmanFilterOptions,
                       allow_failed_reference: bool = False) -> LqgTracker:
    """The two-stage tracker and the two-stage Kalman filter along ``reference``.

    Parameters
    ----------
    plant : Plant
    reference : Reference
    tracker_options : TwoStageTrackerOptions
        Q, R, saturation, goal (as for :func:`~systems.lqr.design_two_stage_tracker`).
    measurement : MeasurementModel
        y = C x + v, continuous or sampled.
    process_noise : ProcessNoise
        w of PSD W in x' = f(x, u) + w.
    filter_options : KalmanFilterOptions
        P0, x̂(t0).
    allow_failed_reference : bool
        Design along a reference of quality "failed" (with a warning) instead of
        refusing it (systems/trajopt/reference_gate.py).

    Returns
    -------
    LqgTracker

    Raises
    ------
    FailedReferenceError
        The reference is "failed" and ``allow_failed_reference`` is False.
    UnobservableError
        The measurement cannot reconstruct the state at the goal or along the reference.
    NotAnEquilibriumError, DimensionError, MatrixConditionError, SolverFailedError
        As the tracker design and :func:`design_kalman_filter` raise them.
    """
    instance_of(plant, "design_lqg_tracker plant", Plant)
    tracker = design_two_stage_tracker(plant, reference, tracker_options,
                                       allow_failed_reference=allow_failed_reference)
    kalman = design_kalman_filter(plant, reference, measurement, process_noise, filter_options,
                                  goal_state=tracker.x_f, goal_input=tracker.u_f,
                                  allow_failed_reference=allow_failed_reference)
    return LqgTracker(tracker=tracker, kalman=kalman)


def lqg_from_tracker(plant: Plant, reference: Reference, tracker: TwoStageTracker,
                     measurement: MeasurementModel, process_noise: ProcessNoise,
                     filter_options: KalmanFilterOptions,
                     allow_failed_reference: bool = False) -> LqgTracker:
    """An :class:`LqgTracker` around an existing two-stage tracker (e.g. the one a comparison
    already runs saturated on the true state): only the filter is designed, along
    ``reference`` with the tracker's goal.

    Raises
    ------
    FailedReferenceError
        ``reference`` is "failed" and ``allow_failed_reference`` is False.
    DimensionError, IdentityMismatchError
        The tracker was designed for another plant.
    UnobservableError, SolverFailedError
        As :func:`design_kalman_filter` raises them.
    """
    instance_of(tracker, "lqg_from_tracker tracker", TwoStageTracker)
    tracker.check_plant(plant)
    kalman = design_kalman_filter(plant, reference, measurement, process_noise, filter_options,
                                  goal_state=tracker.x_f, goal_input=tracker.u_f,
                                  allow_failed_reference=allow_failed_reference)
    return LqgTracker(tracker=tracker, kalman=kalman)


def stationary_costs(A, B, Q, R, K, S, L, C, V, W) -> dict[str, float]:
    """Stationary cost rates E[x^T Q x + u^T R u] at the goal of a linear plant (continuous).

    With the LQR gain K (S its Riccati solution) and the Kalman gain L (P its covariance):
    ``"lqr"`` = tr(S W), the full-state regulator under the process noise;
    ``"estimation"`` = tr(K^T R K P); ``"lqg"`` = their sum (separation principle), with P
    the error covariance of the gain L from (A - L C) P + P (A - L C)^T + W + L V L^T = 0.
    The sum is the LQG cost for the optimal L (the Kalman gain), for which x̂ and x - x̂ are
    uncorrelated; K and S must be the LQR's.

    Raises
    ------
    DimensionError
        Inconsistent sizes.
    """
    A, B, K, L, C = (np.asarray(M, dtype=float) for M in (A, B, K, L, C))
    n = A.shape[0]
    if B.shape[0] != n or K.shape != (B.shape[1], n) or L.shape != (n, C.shape[0]):
        raise DimensionError("stationary_costs: A (n, n), B (n, m), K (m, n), L (n, p), "
                             "C (p, n) expected")
    closed = A - L @ C
    P = lyapunov(closed, W + L @ V @ L.T)
    lqr = float(np.trace(np.asarray(S) @ W))
    estimation = float(np.trace(K.T @ np.asarray(R) @ K @ P))
    return {"lqr": lqr, "estimation": estimation, "lqg": lqr + estimation}
