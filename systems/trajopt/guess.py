"""Initial guesses: the straight line (default), user samples, or warm start from a Reference.

Every method takes its guess as a :class:`Reference` and resamples it onto its
own grid with :func:`resample_guess`, so a reference from any method warm-starts
any other.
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
