"""Output feedback (the paper's Sec. 5.2 future work): measurement model, Kalman filters, LQG.

``design_lqg_tracker(plant, reference, TwoStageTrackerOptions(Q, R), measurement,
process_noise, KalmanFilterOptions(P0))`` returns an :class:`LqgTracker`: the two-stage
LQR tracker and the two-stage Kalman filter (time-varying along the reference, Drake's
steady-state filter at the goal), whose ``controller_system(plant)`` takes the measurement
y and returns u. ``measure_states(plant, names, V)`` builds y = C x + v.
``LqgTracker.save(path)`` and ``LqgTracker.load(path, plant)`` keep a design in the checked
``.npz`` format (systems/estimation/lqg_file.py).
"""

from systems.estimation.consistency import NeesBand, nees, nees_band
from systems.estimation.estimator import (
    ESTIMATE_PORT,
    SampledKalmanFilter,
    kalman_estimator_system,
    raw_measurement_system,
    set_estimate,
)
from systems.estimation.kalman_design import (
    KalmanFilterDesign,
    KalmanFilterOptions,
    design_kalman_filter,
)
from systems.estimation.lqg import (
    ESTIMATORS,
    LqgTracker,
    design_lqg_tracker,
    lqg_from_tracker,
    stationary_costs,
)
from systems.estimation.measurement import (
    DEFAULT_MEASURED_STATES,
    MeasurementModel,
    ProcessNoise,
    measure_states,
    position_states,
)
from systems.estimation.observability import (
    check_observable_along,
    check_observable_at_goal,
    observability_gramian,
    observability_matrix,
)

__all__ = [
    "DEFAULT_MEASURED_STATES", "ESTIMATE_PORT", "ESTIMATORS", "KalmanFilterDesign",
    "KalmanFilterOptions", "LqgTracker", "MeasurementModel", "NeesBand", "ProcessNoise",
    "SampledKalmanFilter", "check_observable_along", "check_observable_at_goal",
    "design_kalman_filter", "design_lqg_tracker", "kalman_estimator_system", "lqg_from_tracker",
    "measure_states", "nees", "nees_band", "observability_gramian", "observability_matrix",
    "position_states", "raw_measurement_system", "set_estimate", "stationary_costs",
]
