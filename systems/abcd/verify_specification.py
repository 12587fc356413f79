r"""An independent check of an automaton-carrying controller: whole sampled runs of the spec.

``verify_specification`` draws initial states in cells x0 whose product state
(delta(q_init, L(x0)), x0) wins -- uniformly inside, or on a corner -- and runs the
closed loop of the *true* disturbed dynamics x' = f(x, u) + w, |w_i| <= W_i, for
``horizon`` samples: at each sample the ``ProductController`` advances its automaton
and gives the input, held over tau while a fine RK4 (``substeps`` per tau, doubled
until two resolutions agree to ``tolerance_cells`` cell widths, Richardson
|x_S - x_2S| / 15 on the first interval) integrates. Disturbances per run: a
constant vertex, a vertex redrawn on each of ``pieces`` pieces of tau, or a uniform
draw per piece (in turn over the runs). Nothing of the abstraction is used.

Each run is then judged by ``specification_check.check_run`` on the regions' boxes,
from the states alone (not the controller's automaton state): first acceptance
within V(q_0, x0) samples, no avoided region at a sample or (with
``between_samples``) at any fine step, and for a recurrence the k-th acceptance
within V(q_0, x0) + (k - 1)(max V + 1) samples for every k the horizon holds
(``RunCheck.meets``). Runs whose automaton state is
lost (a sample outside the winning product states) fail too.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from systems.abcd.controller import STATUS_GOAL, STATUS_OUTSIDE
from systems.abcd.product_controller import ProductController
from systems.abcd.specification import Specification
from systems.abcd.specification_check import check_run
from systems.abcd.successor import rk4_step
from systems.errors import DimensionError, ParameterError, SolverFailedError
from systems.plants.plant import Plant
from systems.validation import finite_array, instance_of, positive_integer, real


@dataclass(frozen=True)
class SpecificationVerificationOptions:
    """Attributes
    ----------
    horizon : int, optional
        Samples per run; default max V(q_0, x0) + 1 (co-safe) or 4 (max V + 1) (Büchi: at
        least three more rounds after the first).
    corner_fraction : float
        Share of initial states on a random corner of their cell.
    pieces : int
        w piecewise constant on this many pieces of tau.
    substeps : int
        Fine RK4 steps per tau to start from (rounded up to a multiple of ``pieces``).
    tolerance_cells : float
    max_substeps : int
    between_samples : bool, optional
        Also fail runs whose fine steps meet an avoided region; default: what the
        controller claims (``inter_sample``).
    """

    horizon: int | None = None
    corner_fraction: float = 0.5
    pieces: int = 4
    substeps: int = 32
    tolerance_cells: float = 1e-6
    max_substeps: int = 1 << 12
    between_samples: bool | None = None

    def __post_init__(self):
        if self.horizon is not None:
            positive_integer(self.horizon, "SpecificationVerificationOptions.horizon")
        real(self.corner_fraction, "SpecificationVerificationOptions.corner_fraction",
             lower=0.0, upper=1.0)
        for name in ("pieces", "substeps", "max_substeps"):
            positive_integer(getattr(self, name), f"SpecificationVerificationOptions.{name}")
        real(self.tolerance_cells, "SpecificationVerificationOptions.tolerance_cells",
             lower=0.0, lower_open=True)


@dataclass(frozen=True)
class SpecificationVerification:
    """What ``verify_specification`` found.

    ``runs`` runs of ``horizon`` samples; ``failed`` of them broke the promise
    (``failed_initial_states`` their x0); ``lost`` lost the automaton state;
    ``first_acceptance_max`` the latest first acceptance, ``fewest_rounds`` the
    fewest acceptances of a run, ``between_samples_violations`` the runs with a fine
    step in an avoided region (counted whether or not claimed).
    """

    description: str
    condition: str
    runs: int
    horizon: int
    failed: int
    lost: int
    first_acceptance_max: float
    fewest_rounds: int
    round_bound: int
    between_samples_violations: int
    between_samples_checked: bool
    failed_initial_states: np.ndarray
    substeps: int
    integration_error_cells: float
    seconds: float

    @property
    def passed(self) -> bool:
        return self.failed == 0

    def summary(self) -> str:
        """E.g. "spec violated in 0 of 200 runs of 60 samples (fewest rounds 3)"."""
        return (f"spec violated in {self.failed} of {self.runs} runs of {self.horizon} samples "
                f"(latest first acceptance {self.first_acceptance_max:g}, fewest acceptances "
                f"{self.fewest_rounds}; fine RK4 {self.substeps} steps per tau)")


def verify_specification(plant: Plant, controller: ProductController,
                         specification: Specification, runs: int = 200, disturbance=None, *,
                         rng: np.random.Generator | None = None,
                         options: SpecificationVerificationOptions | None = None
                         ) -> SpecificationVerification:
    """Run ``controller`` on ``plant`` from sampled winning states; check the spec (module doc)."""
    start = time.perf_counter()
    instance_of(plant, "verify_specification: plant", Plant)
    instance_of(controller, "verify_specification: controller", ProductController)
    instance_of(specification, "verify_specification: specification", Specification)
    options = SpecificationVerificationOptions() if options is None else instance_of(
        options, "verify_specification: options", SpecificationVerificationOptions)
    runs = positive_integer(runs, "verify_specification: runs")
    rng = np.random.default_rng(0) if rng is None else instance_of(
        rng, "verify_specification: rng", np.random.Generator)
    grid = controller.grid
    if grid.dim != plant.n or controller.inputs.shape[1] != plant.m:
        raise DimensionError(f"verify_specification: the controller is for n = {grid.dim}, "
                             f"m = {controller.inputs.shape[1]}; {plant.name} has n = "
                             f"{plant.n}, m = {plant.m}")
    if specification.condition != controller.condition or \
            specification.num_states != controller.num_states:
        raise ParameterError("verify_specification: the specification is not the controller's "
                             f"({specification.condition}, {specification.num_states} states vs "
                             f"{controller.condition}, {controller.num_states}); pass the one "
                             "it was synthesized for")
    W = np.zeros(grid.dim) if disturbance is None else finite_array(
        disturbance, "verify_specification: disturbance", shape=(grid.dim,))
    if np.any(W < 0):
        raise DimensionError(f"verify_specification: disturbance must be >= 0, got {W.tolist()}")
    x0, v0 = _initial_states(controller, runs, options, rng)
    finite = controller.value[controller.value >= 0]
    round_bound = int(finite.max()) + 1
    horizon = options.horizon or (int(v0.max()) + 1 if controller.condition == "co_safe"
                                  else 4 * round_bound)
    between = controller.inter_sample if options.between_samples is None \
        else bool(options.between_samples)
    samples, fine, lost, substeps, error = _simulate(plant, controller, x0, W, horizon, options,
                                                     rng)
    failed = np.zeros(runs, dtype=bool)
    firsts, rounds, crossed = [], [], 0
    phase = np.arange(1, horizon * substeps + 1) / substeps  # fine states, in samples
    for r in range(runs):
        check = check_run(specification, samples[r], fine[r], phase)
        crossed += check.states_in_avoid > 0
        failed[r] = lost[r] or not check.meets(v0[r], round_bound, between)
        firsts.append(check.first_acceptance)
        rounds.append(check.rounds)
    return SpecificationVerification(
        specification.description, specification.condition, runs, horizon,
        int(failed.sum()), int(lost.sum()), float(np.nanmax(firsts)) if np.any(
            np.isfinite(firsts)) else np.nan, int(min(rounds)), round_bound, int(crossed),
        between, x0[failed], substeps, error, time.perf_counter() - start)


def _initial_states(controller: ProductController, runs: int, options, rng):
    """x0 (runs, n) in cells whose initial product state wins, and V(q_0, x0) (runs,)."""
    grid = controller.grid
    q0 = controller.next_state[controller.initial_state]
    value0 = controller.value[q0, np.arange(controller.cells.size)]
    candidates = np.flatnonzero(value0 >= 0)
    if candidates.size == 0:
        raise ParameterError("verify_specification: no initial state wins; nothing to verify")
    pos = candidates[rng.integers(0, candidates.size, size=runs)]
    centers = grid.centers(controller.cells[pos].astype(np.int64))
    corner = rng.uniform(size=runs) < options.corner_fraction
    # Corners of the closed cell, pulled in by a hair so the point quantizes to its own cell.
    offsets = np.where(corner[:, None], rng.choice([-0.5, 0.5], size=centers.shape)
                       * (1 - 1e-9), rng.uniform(-0.5, 0.5, size=centers.shape))
    return centers + offsets * grid.eta, value0[pos].astype(float)


def _disturbances(runs: int, horizon: int, pieces: int, W, rng) -> np.ndarray:
    """(horizon, runs, pieces, n): per run a constant vertex, switching vertices or uniform."""
    n = W.size
    kind = np.arange(runs) % 3
    signs = rng.choice([-1.0, 1.0], size=(horizon, runs, pieces, n))
    signs[:, kind == 0] = signs[:1, kind == 0][:, :, :1]
    uniform = rng.uniform(-1.0, 1.0, size=signs.shape)
    return np.where((kind == 2)[None, :, None, None], uniform, signs) * W


def _step(f, x, U, w, tau, S):
    """Fine RK4 over one tau (S steps, w (P, pieces, n) piecewise constant); every state."""
    pieces = w.shape[1]
    h = tau / S
    out = np.empty((S,) + x.shape)
    x = x.copy()
    for k in range(S):
        w_now = w[:, k * pieces // S]
        rk4_step(lambda X, V, w_now=w_now: f(X, V) + w_now, x, U, h)
        out[k] = x
    return out


def _simulate(plant, controller, x0, W, horizon, options, rng):
    """Samples (runs, horizon, n), fine states (runs, horizon * S, n), lost (runs,)."""
    runs, n = x0.shape
    w = _disturbances(runs, horizon, options.pieces, W, rng)
    S = options.pieces * max(1, -(-options.substeps // options.pieces))
    U0 = controller.lookup(x0, controller.start(x0))[0]
    U0 = np.where(np.isnan(U0), controller.goal_input, U0)
    coarse = _step(plant.f_batch, x0, U0, w[0], controller.tau, S)[-1]
    while True:  # the first interval sets the resolution
        fine = _step(plant.f_batch, x0, U0, w[0], controller.tau, 2 * S)[-1]
        error = float(np.max(np.abs(fine - coarse) / controller.grid.eta)) / 15.0
        S *= 2
        if error <= options.tolerance_cells:
            break
        if S > options.max_substeps:
            raise SolverFailedError(f"verify_specification: the fine integration did not "
                                    f"converge to {options.tolerance_cells:g} cells with {S} "
                                    f"steps per tau (error {error:.3g} cells)", "not converged")
        coarse = fine
    samples = np.empty((horizon, runs, n))
    states = np.empty((horizon, S, runs, n))
    lost = np.zeros(runs, dtype=bool)
    done = np.zeros(runs, dtype=bool)  # a co-safe task completed: nothing promised after
    x, q = x0.copy(), controller.start(x0)
    for k in range(horizon):
        if k:
            q = controller.advance(q, x)
        samples[k] = x
        u, status, _ = controller.lookup(x, q)
        done |= status == STATUS_GOAL
        lost |= (status == STATUS_OUTSIDE) & ~done
        u = np.where(np.isnan(u), controller.goal_input, u)
        u[done] = controller.goal_input
        states[k] = _step(plant.f_batch, x, u, w[k], controller.tau, S)
        x = states[k, -1]
    return (samples.transpose(1, 0, 2), states.reshape(horizon * S, runs, n).transpose(1, 0, 2),
            lost, S, error)


