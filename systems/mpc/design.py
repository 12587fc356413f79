r"""The MPC tracker's design: the sampled linearization along the reference, as plain data.

On the grid t_k = k dt (k = 0..K, K dt >= t_f + H dt) the reference is sampled,
x̄_k = x_ref(t_k), ū_k = u_ref(t_k) (x_f, u_f from t_f on), and the plant is
linearized there, A_k = df/dx, B_k = df/du at (x̄_k, ū_k). With the input held
over [t_k, t_k + dt) (zero-order hold) the deviation δx = x - x̄, δu = u - ū obeys

.. math::

    \delta x_{k+1} = A^d_k \delta x_k + B^d_k \delta u_k + c_k, \qquad
    \begin{bmatrix} A^d_k & B^d_k \\ 0 & I \end{bmatrix}
      = \exp\!\left(\begin{bmatrix} A_k & B_k \\ 0 & 0 \end{bmatrix} dt\right),

to first order in the deviation (A^d, B^d hold the linearization at the sample's
start, so they are the flow's derivatives up to O(dt^2)), with
c_k = Φ_dt(x̄_k, ū_k) - x̄_{k+1} the one-sample defect of the sampled reference
(Φ_dt the plant's flow under the held ū_k, RK4 with ``DEFECT_SUBSTEPS`` substeps;
zero at the goal). The terminal weight at the end of a
horizon is the two-stage tracker's cost-to-go matrix, S(t_k) of stage 2 for
t_k < t_f and S_stage1 after, so that with no constraint active the QP
(:mod:`systems.mpc.qp`) is the finite-horizon discrete LQR whose terminal cost is
the two-stage tracker's: its law tends to the tracker's u_ref(t) - K(t) δx as
dt -> 0. Path constraints h(x, u) >= margin are linearized on the same grid,
h(x̄_k + δx, ū_k + δu) ≈ h_k + H^x_k δx + H^u_k δu.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

from systems.box import Box
from systems.errors import DimensionError
from systems.lqr.tracker import TwoStageTracker
from systems.mpc.options import MpcOptions
from systems.plants.plant import Plant
from systems.validation import instance_of

DEFECT_SUBSTEPS = 8
"""RK4 substeps of the flow Φ_dt in the defect c_k."""

TAYLOR_ORDER = 12
"""Terms of the Taylor series of exp(M) after scaling |M| below 1/2 (error below 1e-16)."""


@dataclass(frozen=True, eq=False)
class MpcDesign:
    """The MPC tracker as plain data (module docstring); picklable.

    Attributes
    ----------
    tracker : TwoStageTracker
        The two-stage design: the terminal weights, and the law a failed solve falls back to.
    options : MpcOptions
    times : ndarray (K+1,)
        t_k = k dt.
    x_ref, u_ref : ndarray (K+1, n), (K+1, m)
        x̄_k, ū_k.
    Ad, Bd, c : ndarray (K+1, n, n), (K+1, n, m), (K+1, n)
        The sampled deviation dynamics.
    S : ndarray (K+1, n, n)
        The terminal weight S(t_k).
    path_value, path_state_jacobian, path_input_jacobian : ndarray
        (K+1, p), (K+1, p, n), (K+1, p, m): h_k - margin, H^x_k, H^u_k (p = 0 without
        path constraints).
    state_lower, state_upper : ndarray (n,)
        The soft state box (+-inf where unbounded).
    deviation_bound : ndarray (n,)
        The soft bound on |x - x̄_k| (inf where unbounded).
    input_lower, input_upper : ndarray (m,)
        The hard input box (the plant's).
    plant_identity : dict
    """

    tracker: TwoStageTracker
    options: MpcOptions
    times: np.ndarray
    x_ref: np.ndarray
    u_ref: np.ndarray
    Ad: np.ndarray
    Bd: np.ndarray
    c: np.ndarray
    S: np.ndarray
    path_value: np.ndarray
    path_state_jacobian: np.ndarray
    path_input_jacobian: np.ndarray
    state_lower: np.ndarray
    state_upper: np.ndarray
    deviation_bound: np.ndarray
    input_lower: np.ndarray
    input_upper: np.ndarray
    plant_identity: dict = field(default_factory=dict)

    @property
    def num_states(self) -> int:
        return int(self.x_ref.shape[1])

    @property
    def num_inputs(self) -> int:
        return int(self.u_ref.shape[1])

    @property
    def num_path(self) -> int:
        return int(self.path_value.shape[1])

    @property
    def sample_period(self) -> float:
        return self.options.sample_period

    @property
    def horizon(self) -> int:
        return self.options.horizon

    def index(self, t: float) -> int:
        """The grid index of the sample at time t (nearest k; t beyond the grid: its last)."""
        return int(min(max(round(float(t) / self.sample_period), 0), self.times.size - 1))

    def window(self, k: int) -> np.ndarray:
        """Grid indices k, k+1, ..., k+H (clamped to the grid's last, the goal)."""
        return np.minimum(np.arange(k, k + self.horizon + 1), self.times.size - 1)

    def fallback(self, t: float, x) -> np.ndarray:
        """The two-stage law at (t, x), saturated to the input box (the failure fallback)."""
        u = self.tracker.with_saturation(False).control(t, x)
        return np.clip(u, self.input_lower, self.input_upper)


def design_mpc(plant: Plant, tracker: TwoStageTracker, options: MpcOptions,
               allow_identity_mismatch: bool = False,
               allow_failed_reference: bool = False) -> MpcDesign:
    """Sample the linearization along ``tracker``'s reference for the MPC (module docstring).

    Parameters
    ----------
    plant : Plant
        The plant ``tracker`` was designed for (checked: ``TwoStageTracker.check_plant``).
    tracker : TwoStageTracker
        Its x_ref, u_ref, S(t), S_stage1 and law.
    options : MpcOptions
    allow_failed_reference : bool
        Design along a tracker whose reference is "failed" (with a warning) instead of
        refusing it (``TwoStageTracker.check_reference``).

    Raises
    ------
    FailedReferenceError
        The tracker's reference is "failed" and ``allow_failed_reference`` is False.
    DimensionError, IdentityMismatchError
        A tracker of another plant, a state box or path constraint of the wrong size.
    """
    instance_of(plant, "design_mpc plant", Plant)
    instance_of(tracker, "design_mpc tracker", TwoStageTracker)
    instance_of(options, "design_mpc options", MpcOptions)
    tracker.check_plant(plant, allow_identity_mismatch)
    tracker.check_reference("design_mpc", allow_failed_reference)
    dt, n, m = options.sample_period, plant.n, plant.m
    count = int(math.ceil(max(tracker.t_f, 0.0) / dt)) + options.horizon + 2
    times = dt * np.arange(count)
    x_ref, u_ref, S = _sampled_reference(tracker, times)
    A = np.empty((count, n, n))
    B = np.empty((count, n, m))
    for k in range(count):
        A[k], B[k] = plant.jacobians(x_ref[k], u_ref[k])
    Ad, Bd = zero_order_hold(A, B, dt)
    c = np.zeros((count, n))
    c[:-1] = held_input_flow(plant, x_ref[:-1], u_ref[:-1], dt) - x_ref[1:]
    box = options.state_box if options.state_box is not None else plant.state_box
    if box is None:
        box = Box(np.full(n, -np.inf), np.full(n, np.inf))
    if box.dim != n:
        raise DimensionError(f"design_mpc: MpcOptions.state_box has dimension {box.dim}, the "
                             f"plant has n = {n}")
    deviation = np.full(n, np.inf) if options.deviation_bound is None else \
        options.deviation_bound
    if deviation.size != n:
        raise DimensionError(f"design_mpc: MpcOptions.deviation_bound has {deviation.size} "
                             f"components, the plant has n = {n}")
    value, hx, hu = linearized_path(options.path_constraints, x_ref, u_ref)
    return MpcDesign(
        tracker=tracker, options=options, times=times, x_ref=x_ref, u_ref=u_ref, Ad=Ad, Bd=Bd,
        c=c, S=S, path_value=value, path_state_jacobian=hx, path_input_jacobian=hu,
        state_lower=np.array(box.lower, dtype=float), state_upper=np.array(box.upper, float),
        deviation_bound=np.array(deviation, dtype=float),
        input_lower=np.array(plant.input_box.lower, float),
        input_upper=np.array(plant.input_box.upper, float), plant_identity=plant.identity())


def _sampled_reference(tracker: TwoStageTracker, times: np.ndarray):
    """x̄_k, ū_k, S(t_k): the reference on [t0, t_f), the goal and S_stage1 from t_f on."""
    count, n = times.size, tracker.num_states
    x = np.empty((count, n))
    u = np.empty((count, tracker.num_inputs))
    S = np.empty((count, n, n))
    for k, t in enumerate(times):
        if t >= tracker.t_f:
            x[k], u[k], S[k] = tracker.x_f, tracker.u_f, tracker.S_stage1
            continue
        s = max(t, tracker.t0)
        x[k] = tracker.x_ref.value(s).reshape(-1)
        u[k] = tracker.u_ref.value(s).reshape(-1)
        S[k] = tracker.S.value(s)
    return x, u, 0.5 * (S + np.swapaxes(S, 1, 2))


def matrix_exponential(M: np.ndarray) -> np.ndarray:
    """exp(M) for a batch of square matrices (..., N, N): scaling, Taylor series, squaring."""
    norm = float(np.max(np.sum(np.abs(M), axis=-1))) if M.size else 0.0
    squarings = max(0, int(math.ceil(math.log2(norm / 0.5)))) if norm > 0.5 else 0
    scaled = M / (2.0 ** squarings)
    identity = np.broadcast_to(np.eye(M.shape[-1]), M.shape)
    term, total = identity.copy(), identity.copy()
    for order in range(1, TAYLOR_ORDER + 1):
        term = term @ scaled / order
        total = total + term
    for _ in range(squarings):
        total = total @ total
    return total


def zero_order_hold(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(A^d, B^d) of x' = A x + B u with u held for dt: blocks of exp([[A, B], [0, 0]] dt)."""
    n, m = A.shape[-1], B.shape[-1]
    M = np.zeros(A.shape[:-2] + (n + m, n + m))
    M[..., :n, :n] = A * dt
    M[..., :n, n:] = B * dt
    E = matrix_exponential(M)
    return E[..., :n, :n], E[..., :n, n:]


def held_input_flow(plant: Plant, X: np.ndarray, U: np.ndarray, dt: float) -> np.ndarray:
    """Φ_dt(x_k, u_k) for every row: RK4 with ``DEFECT_SUBSTEPS`` substeps, u held."""
    h = dt / DEFECT_SUBSTEPS
    x = np.array(X, dtype=float)
    for _ in range(DEFECT_SUBSTEPS):
        k1 = plant.f_batch(x, U)
        k2 = plant.f_batch(x + 0.5 * h * k1, U)
        k3 = plant.f_batch(x + 0.5 * h * k2, U)
        k4 = plant.f_batch(x + h * k3, U)
        x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def linearized_path(constraints, X: np.ndarray, U: np.ndarray):
    """(h_k - margin, H^x_k, H^u_k) of every path constraint at every grid point."""
    count, n = X.shape
    m = U.shape[1]
    p = sum(c.size for c in constraints)
    value, hx, hu = np.zeros((count, p)), np.zeros((count, p, n)), np.zeros((count, p, m))
    for k in range(count):
        xu = InitializeAutoDiff(np.concatenate([X[k], U[k]])).reshape(-1)
        rows = []
        margins = []
        for constraint in constraints:
            rows.extend(np.asarray(constraint.function(xu[:n], xu[n:]), dtype=object).reshape(-1))
            margins.extend([constraint.margin] * constraint.size)
        if not rows:
            continue
        rows = np.array(rows, dtype=object)
        if rows.size != p:
            raise DimensionError(f"design_mpc: the path constraints return {rows.size} values, "
                                 f"their sizes add up to {p}")
        gradient = ExtractGradient(rows)
        value[k] = ExtractValue(rows).reshape(-1) - np.asarray(margins)
        hx[k], hu[k] = gradient[:, :n], gradient[:, n:]
    return value, hx, hu
