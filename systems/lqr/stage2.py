"""Stage 2: finite-horizon LQR along the reference (paper Sec. 3.3, eq. 3.3.7-3.3.12).

Linearizing about the reference, x̄ = x - x_ref(t), ū = u - u_ref(t)
(eq. 3.3.7-3.3.8), the cost (eq. 3.3.9)

.. math::

    J = \\bar x^T(t_f) Q_f \\bar x(t_f)
        + \\int_{t_0}^{t_f} [\\bar x^T Q \\bar x + \\bar u^T R \\bar u] \\, dt

is minimized by u = u_ref(t) - K(t) (x - x_ref(t)) with K = R^{-1} B^T(t) S(t)
(eq. 3.3.12), S the solution of the Riccati ODE (3.2.27) integrated backward
from S(t_f) = Q_f = S_stage1 (eq. 3.3.11).

Drake's ``FiniteHorizonLinearQuadraticRegulator`` does this and also keeps
the affine term of the linearization, c(t) = f(x_ref, u_ref) - x_ref'(t),
which is zero for a dynamically exact reference and small (the defect of
the transcription) for a collocated one. Its law is
u = u_ref - K (x - x_ref) - k0(t); k0 is kept and reported.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.systems.controllers import (
    FiniteHorizonLinearQuadraticRegulator,
    FiniteHorizonLinearQuadraticRegulatorOptions,
)
from pydrake.trajectories import PiecewisePolynomial

from systems.errors import DimensionError, SolverFailedError
from systems.fileformat import check_identity
from systems.plants.plant import Plant
from systems.trajopt.reference import Reference
from systems.validation import instance_of
from systems.weights import (
    validated_positive_definite,
    validated_positive_semidefinite,
    validated_weights,
)


@dataclass(frozen=True, eq=False)
class Stage2Result:
    """The time-varying gains along the reference on [t0, t_f].

    Attributes
    ----------
    K : PiecewisePolynomial, (m, n)
        K(t) = R^{-1} B^T(t) S(t), eq. (3.3.12).
    S : PiecewisePolynomial, (n, n)
        Solution of the Riccati ODE (3.2.27) with S(t_f) = Q_f (eq. 3.3.11).
    k0 : PiecewisePolynomial, (m, 1)
        Affine correction of Drake's law (zero for a dynamically exact reference).
    t0, t_f : float
    solve_s : float
        Wall time of the Riccati solve.
    """

    K: PiecewisePolynomial
    S: PiecewisePolynomial
    k0: PiecewisePolynomial
    t0: float
    t_f: float
    solve_s: float


DYNAMICS_IDENTITY = ("n", "m", "state_names", "input_names", "dynamics_sha256")
"""The parts of ``Plant.identity()`` a reference must share with the plant a tracker is
designed for: its dynamics. The bounds may differ (a reference solved under tighter
input bounds than the actuator's is a valid reference)."""


def check_reference_matches(plant: Plant, reference: Reference,
                            allow_identity_mismatch: bool = False) -> None:
    """Refuse a reference solved for other dynamics than ``plant``'s.

    Linearizing one plant along another plant's trajectory gives gains that look
    fine and track nothing (a reference of a 1 kg pendulum on a 2 kg one), so the
    reference's recorded identity is compared on :data:`DYNAMICS_IDENTITY`. A
    reference without an identity (built by hand) is checked on n and m only.

    Raises
    ------
    DimensionError
        The reference's n, m differ from the plant's.
    IdentityMismatchError
        Its dynamics differ, unless ``allow_identity_mismatch`` (then a warning).
    """
    instance_of(plant, "plant", Plant)
    instance_of(reference, "reference", Reference)
    if reference.num_states != plant.n or reference.num_inputs != plant.m:
        raise DimensionError(
            f"reference has n = {reference.num_states}, m = {reference.num_inputs} but "
            f"{plant.name} has n = {plant.n}, m = {plant.m}; use a reference of this plant"
        )
    if not reference.plant_identity:
        return
    given, stored = plant.identity(), reference.plant_identity
    check_identity({k: given.get(k) for k in DYNAMICS_IDENTITY} | {"kind": "plant"},
                   {k: stored.get(k) for k in DYNAMICS_IDENTITY} | {"kind": "plant"},
                   f"the reference given to the tracker design for {plant.name} (solve it "
                   "for this plant, or pass allow_identity_mismatch=True to design on "
                   "purpose along another plant's trajectory)", allow_identity_mismatch)


def design_stage2(
    plant: Plant,
    reference: Reference,
    Q,
    R,
    Qf,
    use_square_root_method: bool = False,
    allow_identity_mismatch: bool = False,
) -> Stage2Result:
    """Finite-horizon LQR along ``reference`` with terminal weight ``Qf`` (eq. 3.3.9-3.3.12).

    Parameters
    ----------
    plant : Plant
    reference : Reference
        x_ref(t) (cubic Hermite) and u_ref(t); its [t0, t_f] is the horizon.
    Q, R : array_like
        Running weights, Q = Q^T >= 0, R = R^T > 0.
    Qf : array_like
        Terminal weight, S(t_f) = Qf; the two-stage design passes S_stage1.
        Positive semidefinite; positive definite if ``use_square_root_method``.
    use_square_root_method : bool
        Drake's square-root Riccati integration (needs Qf > 0).
    allow_identity_mismatch : bool
        Accept a reference solved for other dynamics (see
        :func:`check_reference_matches`), with a logged warning.

    Raises
    ------
    DimensionError, IdentityMismatchError, MatrixConditionError, SolverFailedError
    """
    check_reference_matches(plant, reference, allow_identity_mismatch)
    instance_of(use_square_root_method, "design_stage2 use_square_root_method", (bool, np.bool_))
    Q, R = validated_weights(Q, R, plant.n, plant.m)
    if use_square_root_method:
        Qf = validated_positive_definite(Qf, plant.n, "Qf")
    else:
        Qf = validated_positive_semidefinite(Qf, plant.n, "Qf")
    system = plant.drake_system()
    context = system.CreateDefaultContext()
    system.get_input_port(0).FixValue(context, reference.u(reference.t0))
    options = FiniteHorizonLinearQuadraticRegulatorOptions()
    options.Qf = Qf
    options.x0 = reference.state_trajectory()
    options.u0 = reference.input_trajectory()
    options.use_square_root_method = bool(use_square_root_method)
    start = time.perf_counter()
    try:
        result = FiniteHorizonLinearQuadraticRegulator(
            system, context, reference.t0, reference.t_f, Q, R, options
        )
    except RuntimeError as error:
        raise SolverFailedError(
            f"stage 2: the Riccati ODE along the reference of {plant.name} failed ({error})",
            status="riccati_failed",
        ) from error
    solve_s = time.perf_counter() - start
    S_final = result.S.value(reference.t_f)
    if not np.all(np.isfinite(S_final)) or not np.all(np.isfinite(result.S.value(reference.t0))):
        raise SolverFailedError(
            "stage 2: S(t) is not finite; the Riccati ODE diverged along the reference",
            status="riccati_diverged",
        )
    return Stage2Result(
        K=result.K, S=result.S, k0=result.k0, t0=reference.t0, t_f=reference.t_f,
        solve_s=solve_s,
    )
