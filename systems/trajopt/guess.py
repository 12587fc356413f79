r"""Initial guesses: one for a single solve, K structurally different ones for multi-start.

A single solve starts from the straight line, the held start (:func:`held_start`), user
samples, or a warm start from a Reference; without a guess ``solve_trajectory`` solves from
both the straight line and the held start and keeps the better. Every method takes its guess
as a :class:`Reference` and resamples it onto its own grid with :func:`resample_guess`, so a
reference from any method warm-starts any other.

Multi-start guesses, each drawn from a seeded Generator: trajectory problems have several
local optima (the cart-pole swings up in one or two pumps, left or right first), and a solver
converges to the one whose basin holds its initial guess. :func:`start_guesses` returns K
guesses:

0. ``"first"``: the caller's guess, or the straight line from start to goal;
1. ``"rollout"``: the plant simulated (RK4) from the start under a random smooth
   input :math:`u(t) = \mathrm{clip}(a \sin(2\pi f t / t_f + \varphi))` within
   the input box (pumping, as energy shaping does), then bent linearly onto
   the goal, :math:`x(t) + (t / t_f)(x_g - x(t_f))`;
2. ``"perturbed"``: the first guess plus smooth bumps
   :math:`\sum_{j=1,2} a_{ij} \sin(j \pi t / t_f)` on every state (a_ij normal,
   scaled by the state's span), the input perturbed alike;
3. ``"t_f"`` (free t_f only): the straight line over a t_f spread geometrically
   across the bounds (a t_f homotopy).

Kinds 1-3 repeat in turn until K guesses are drawn.
"""

from __future__ import annotations

import numpy as np

from systems.errors import DimensionError
from systems.trajopt.problem import TrajectoryProblem
from systems.trajopt.reference import Reference


def straight_line(problem: TrajectoryProblem) -> Reference:
    """x(t) linear from the start to the goal point over ``problem.t_f_guess``, u = 0."""
    t_f = problem.t_f_guess
    x0, xg = problem.start_point, problem.goal_point
    slope = (xg - x0) / t_f
    return Reference(
        times=np.array([0.0, t_f]),
        states=np.column_stack([x0, xg]),
        state_derivatives=np.column_stack([slope, slope]),
        inputs=np.zeros((problem.m, 2)),
        input_interpolation="foh",
        method="straight_line_guess",
    )


def held_start(problem: TrajectoryProblem) -> Reference:
    """x_k = x_0 at every knot t_k = k t_f / N but the last, x_N = x_g; u = 0, xdot = 0.

    The state stays at the start and reaches the goal only over the last segment (the
    Hermite cubic with zero end slopes), over ``problem.t_f_guess``. From it the solver
    builds the motion from the start outward rather than bending the straight line; on
    swing-ups it lands in other basins than the straight line (second default start of
    :func:`systems.trajopt.solve.solve_trajectory`).
    """
    N, t_f = problem.num_segments, problem.t_f_guess
    states = np.repeat(problem.start_point[:, None], N + 1, axis=1)
    states[:, -1] = problem.goal_point
    return Reference(
        times=np.linspace(0.0, t_f, N + 1), states=states,
        state_derivatives=np.zeros_like(states), inputs=np.zeros((problem.m, N + 1)),
        input_interpolation="foh", method="held_start_guess",
    )


def guess_from_samples(times, states, inputs) -> Reference:
    """A user guess from samples: times (K,), states (n, K), inputs (m, K).

    Derivatives for the Hermite spline come from finite differences.
    """
    t = np.asarray(times, dtype=float)
    x = np.atleast_2d(np.asarray(states, dtype=float))
    u = np.atleast_2d(np.asarray(inputs, dtype=float))
    if x.shape[-1] != t.size or u.shape[-1] != t.size:
        raise DimensionError(
            f"guess_from_samples: states {x.shape} and inputs {u.shape} need {t.size} columns"
        )
    return Reference(times=t, states=x, state_derivatives=np.gradient(x, t, axis=1),
                     inputs=u, input_interpolation="foh", method="user_guess")


def guess_final_time(problem: TrajectoryProblem, guess: Reference) -> float:
    """The guess's duration, clamped into the problem's t_f bounds."""
    return float(np.clip(guess.t_f - guess.t0, problem.t_f_lower, problem.t_f_upper))


def resample_guess(
    problem: TrajectoryProblem, guess: Reference | None, fractions: np.ndarray
) -> tuple[float, np.ndarray, np.ndarray]:
    """(t_f, x (n, K), u (m, K)) of the guess at times ``fractions * t_f``, fractions in [0, 1].

    The guess is stretched onto [0, t_f] when its duration lies outside the
    t_f bounds.
    """
    guess = straight_line(problem) if guess is None else guess
    if guess.num_states != problem.n or guess.num_inputs != problem.m:
        raise DimensionError(
            f"initial guess is (n, m) = ({guess.num_states}, {guess.num_inputs}); the problem "
            f"needs ({problem.n}, {problem.m})"
        )
    t_f = guess_final_time(problem, guess)
    s = guess.t0 + np.asarray(fractions, dtype=float) * (guess.t_f - guess.t0)
    return t_f, guess.x(s), guess.u(s)


# -- multi-start guesses --------------------------------------------------------------------------

GUESS_SAMPLES = 81
"""Samples per drawn guess (each method resamples it onto its own grid)."""

ROLLOUT_SUBSTEPS = 4


def _spans(problem: TrajectoryProblem) -> np.ndarray:
    """How far each state moves or may move: |x_g - x_0|, the state box where finite, else 1."""
    span = np.abs(problem.goal_point - problem.start_point)
    box = problem.state_box.upper - problem.state_box.lower
    span = np.where(np.isfinite(box) & (span == 0), box / 4.0, span)
    return np.where(span > 0, span, 1.0)


def _input_span(problem: TrajectoryProblem) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = problem.input_box.lower, problem.input_box.upper
    center = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), 0.0)
    half = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (hi - lo), 1.0)
    return center, half


def _samples(guess: Reference, times: np.ndarray) -> Reference:
    states = guess.x(guess.t0 + times / times[-1] * (guess.t_f - guess.t0))
    inputs = guess.u(guess.t0 + times / times[-1] * (guess.t_f - guess.t0))
    return _reference(times, states, inputs, guess.method)


def _reference(times, states, inputs, label: str) -> Reference:
    return Reference(times=times, states=states, state_derivatives=np.gradient(states, times,
                     axis=1), inputs=inputs, input_interpolation="foh", method=label)


def rollout_guess(problem: TrajectoryProblem, rng: np.random.Generator) -> Reference:
    """Kind 1 of the module docstring."""
    t_f = problem.t_f_guess
    t = np.linspace(0.0, t_f, GUESS_SAMPLES)
    center, half = _input_span(problem)
    amplitude = rng.uniform(0.3, 1.0, problem.m) * half * rng.choice([-1.0, 1.0], problem.m)
    frequency = rng.integers(1, 4, problem.m)
    phase = rng.uniform(0.0, 0.5 * np.pi, problem.m)
    u = center[:, None] + amplitude[:, None] * np.sin(
        2 * np.pi * frequency[:, None] * t[None, :] / t_f + phase[:, None])
    u = np.clip(u, problem.input_box.lower[:, None], problem.input_box.upper[:, None])
    x = np.empty((problem.n, t.size))
    x[:, 0] = problem.start_point
    step = (t[1] - t[0]) / ROLLOUT_SUBSTEPS
    f = problem.plant.f
    for k in range(t.size - 1):
        z = x[:, k]
        for _ in range(ROLLOUT_SUBSTEPS):
            k1 = f(z, u[:, k])
            k2 = f(z + 0.5 * step * k1, u[:, k])
            k3 = f(z + 0.5 * step * k2, u[:, k])
            k4 = f(z + step * k3, u[:, k])
            z = z + step / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        if not np.all(np.isfinite(z)):  # the rollout escaped: freeze it there
            z = x[:, k]
        x[:, k + 1] = z
    x = x + (t / t_f)[None, :] * (problem.goal_point - x[:, -1])[:, None]
    return _reference(t, x, u, "rollout_guess")


def perturbed_guess(problem: TrajectoryProblem, first: Reference, rng: np.random.Generator,
                    scale: float) -> Reference:
    """Kind 2 of the module docstring."""
    t = np.linspace(0.0, first.t_f - first.t0, GUESS_SAMPLES)
    base = _samples(first, t)
    modes = np.array([np.sin(j * np.pi * t / t[-1]) for j in (1, 2)])  # (2, K)
    bumps = rng.normal(0.0, scale, (problem.n, 2)) * _spans(problem)[:, None]
    center, half = _input_span(problem)
    input_bumps = rng.normal(0.0, scale, (problem.m, 2)) * half[:, None]
    inputs = np.clip(base.inputs + input_bumps @ modes, problem.input_box.lower[:, None],
                     problem.input_box.upper[:, None])
    return _reference(t, base.states + bumps @ modes, inputs, "perturbed_guess")


def final_time_guess(problem: TrajectoryProblem, index: int, count: int) -> Reference:
    """Kind 3 of the module docstring: the straight line over the index-th of ``count`` t_f."""
    lo, hi = problem.t_f_lower, problem.t_f_upper
    t_f = float(np.geomspace(lo, hi, count + 2)[1 + index % count])
    line = straight_line(problem)
    _, x, u = resample_guess(problem, line, np.linspace(0.0, 1.0, GUESS_SAMPLES))
    return _reference(np.linspace(0.0, t_f, GUESS_SAMPLES), x, u, "t_f_guess")


def start_guesses(problem: TrajectoryProblem, count: int, rng: np.random.Generator,
                  first: Reference | None = None, scale: float = 0.3
                  ) -> list[tuple[str, Reference]]:
    """K = ``count`` (kind, guess) pairs, the first one ``first`` (default the straight line)."""
    first = straight_line(problem) if first is None else first
    kinds = ["rollout", "perturbed"] + (["t_f"] if problem.free_final_time else [])
    guesses = [("first", first)]
    for i in range(count - 1):
        kind = kinds[i % len(kinds)]
        if kind == "rollout":
            guesses.append((kind, rollout_guess(problem, rng)))
        elif kind == "perturbed":
            guesses.append((kind, perturbed_guess(problem, first, rng, scale)))
        else:
            guesses.append((kind, final_time_guess(problem, i // len(kinds), max(
                1, (count - 1) // len(kinds)))))
    return guesses
