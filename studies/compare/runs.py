"""The comparison's simulations: the same initial states and disturbances for every controller.

- initial states: x_ref(t_start) and states uniform in the tube's first node box
  x_ref(t_start) +- delta, the same for every controller;
- disturbance classes: ``none`` (the same diagram with W = 0, so the
  integrator still stops at every k tau), ``uniform`` and ``vertex``
  (``diagrams.disturbance``, redrawn every tau from the run's seed) and
  ``worst``: a piecewise-constant w searched for each controller and initial
  state (``diagrams.worst_case``) to maximize the judge's ``badness``;
- the horizon T of every run: the tube's window, or the largest ABCD value
  V(x0) tau among the winning initial states if longer, plus one tau;
- each controller's guarantee: ABCD's certified ball (the largest ball around
  x_ref(t_start) inside its winning cells) and the LQR's region of attraction
  estimated by ``diagrams.region_of_attraction`` with the same judge (vertex
  disturbances; sampled, not a certificate).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from diagrams.abcd_loop import AbcdClosedLoopFactory
from diagrams.closed_loop import TrackingClosedLoopFactory
from diagrams.disturbance import BoundedDisturbance
from diagrams.monte_carlo import MonteCarloOptions, MonteCarloSamples, run_monte_carlo
from diagrams.mpc_loop import MpcClosedLoopFactory
from diagrams.region_of_attraction import RegionOfAttractionOptions, estimate_radii
from diagrams.worst_case import WorstCaseOptions, search_worst_disturbance
from studies.compare.cases import ComparisonCase
from studies.compare.judge import SolvingTubeJudge
from systems.abcd.controller import Controller
from systems.errors import ParameterError
from systems.mpc import MpcDesign

CLASSES = ("none", "uniform", "vertex")
"""The drawn disturbance classes (``worst`` is searched)."""

STEPS_PER_SAMPLE = 10
"""max_step_size = tau / STEPS_PER_SAMPLE: the density of the dense check."""


@dataclass(frozen=True)
class RunSizes:
    """How much each case runs (quick or full)."""

    runs: int
    worst_starts: int
    worst: WorstCaseOptions
    roa_samples: int
    roa_steps: int


def initial_states(case: ComparisonCase, count: int, rng: np.random.Generator) -> np.ndarray:
    """x_ref(t_start), then ``count - 1`` states uniform in x_ref(t_start) +- delta: (count, n)."""
    center, delta = case.tube.node_states[0], case.tube.delta
    others = center + (2.0 * rng.random((max(count - 1, 0), center.size)) - 1.0) * delta
    return np.vstack([center[None, :], others])


def winning_values(controllers: dict, states: np.ndarray) -> dict[str, np.ndarray]:
    """V(x0) of every ABCD controller at every state (-1 where it loses)."""
    return {name: c.lookup(states)[2] for name, c in controllers.items()
            if isinstance(c, Controller)}


def horizon(case: ComparisonCase, values: dict[str, np.ndarray]) -> float:
    """T: the window, or the largest winning V(x0) tau if longer, plus one tau."""
    longest = max([float(v.max()) for v in values.values() if v.size] + [0.0]) * case.tau
    return max(case.window, longest) + case.tau


def disturbance(case: ComparisonCase, kind: str) -> BoundedDisturbance:
    """The case's source of class ``kind``; "none" is the same source with W = 0."""
    if kind == "none":
        return BoundedDisturbance(np.zeros_like(case.disturbance_bound), case.tau, "uniform")
    return BoundedDisturbance(case.disturbance_bound, case.tau, kind)


def factory(case: ComparisonCase, controller, source):
    """The closed-loop factory of a tracker, an MPC design or an ABCD controller with
    ``source``."""
    if isinstance(controller, Controller):
        return AbcdClosedLoopFactory(case.plant, controller, source)
    if isinstance(controller, MpcDesign):
        return MpcClosedLoopFactory(case.plant, controller, source)
    return TrackingClosedLoopFactory(case.plant, controller, source, log_input=True)


def judge_of(case: ComparisonCase, controller):
    """The case's judge; an MPC's adds its solve log (``SolvingTubeJudge``)."""
    if isinstance(controller, MpcDesign):
        return SolvingTubeJudge(case.judge())
    return case.judge()


def simulation_options(case: ComparisonCase, runs: int, keep: int = 0) -> MonteCarloOptions:
    return MonteCarloOptions(workers=2, chunk_size=max(1, runs // 4),
                             max_step_size=case.tau / STEPS_PER_SAMPLE, keep_trajectories=keep)


def compute_per_sample_ms(case: ComparisonCase, mc, end: float) -> float:
    """Simulation time per sample of the runs (plant, controller, loggers), in ms."""
    samples = mc.num_runs * (int(np.floor(end / case.tau + 1e-9)) + 1)
    return 1e3 * mc.simulation_s / samples if samples else float("nan")


def run_class(case: ComparisonCase, controller, kind: str, states: np.ndarray, end: float,
              rng: np.random.Generator, keep: int = 0, progress=None, executor=None):
    """Every initial state under disturbance class ``kind``: a MonteCarloResult (on the worker
    pool, or on ``executor``: the few MPC runs cost less than a pool's start-up)."""
    if kind not in CLASSES:
        raise ParameterError(f"run_class: kind must be one of {CLASSES}, got {kind!r}")
    count = states.shape[0]
    samples = MonteCarloSamples(states, np.zeros(count), np.full(count, end),
                                rng.integers(0, 2**62, size=count))
    return run_monte_carlo(factory(case, controller, disturbance(case, kind)),
                           judge_of(case, controller), samples,
                           simulation_options(case, count, keep), progress, f"{case.name} {kind}",
                           executor)


def search_worst(case: ComparisonCase, controller, state: np.ndarray, end: float,
                 rng: np.random.Generator, options: WorstCaseOptions):
    """The worst piecewise-constant w found for one controller and initial state."""
    judge = case.judge()
    return search_worst_disturbance(
        factory(case, controller, None), case.disturbance_bound, case.tau, judge.badness, state,
        0.0, end, rng, options, simulation_options(case, 1))


def lqr_region_of_attraction(case: ComparisonCase, tracker, end: float,
                             rng: np.random.Generator, sizes: RunSizes):
    """Sampled radius around x_ref(t_start) from which every run succeeds (vertex w)."""
    options = RegionOfAttractionOptions(
        samples_per_trial=sizes.roa_samples, radius_upper=float(np.linalg.norm(case.tube.delta)),
        bisection_steps=sizes.roa_steps, region="ball", settle_time=end - case.window)
    return estimate_radii(factory(case, tracker, disturbance(case, "vertex")), case.judge(),
                          case.window_reference(), [0.0], rng, options,
                          simulation_options(case, sizes.roa_samples))


def winning_ball_radius(controller: Controller, center: np.ndarray) -> float:
    """Radius (2-norm) of the largest ball around ``center`` inside the winning cells.

    Every point of a winning cell wins, so this ball is certified (as the
    abstraction is, and as ``verify_controller`` checks). Outside the
    controller's grid nothing wins.
    """
    grid = controller.grid
    winning = np.zeros(grid.num_cells, dtype=bool)
    winning[controller.cells] = True
    if controller.winning_index(center[None, :])[0] < 0:
        return 0.0
    box = grid.covered_box
    radius = float(np.min(np.minimum(center - box.lower, box.upper - center)))
    losing = np.flatnonzero(~winning)
    for first in range(0, losing.size, 1 << 18):
        centres = grid.centers(losing[first:first + (1 << 18)])
        gap = np.maximum(np.abs(centres - center) - 0.5 * grid.eta, 0.0)
        radius = min(radius, float(np.min(np.linalg.norm(gap, axis=1))))
    return radius
