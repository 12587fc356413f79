r"""Path constraints between the constraint points: h(x, u) >= 0 on a dense sampling.

The transcriptions impose h(x, u) >= 0 (eq. 2.1.3d) at their knots and,
on request, at ``TrajectoryProblem.path_points_per_segment`` extra points per
segment. Between those points nothing is imposed, so a reference can cut
into an obstacle. :func:`path_violations` samples

- the reference itself, x_ref(t) and u_ref(t), at ``samples_per_interval``
  points per knot interval, and
- the open-loop replay (the plant simulated under u_ref), where given,

and reports, per constraint component, the most negative h found, where
(time) and on which trajectory. The violation is max(0, -h) in the units of
h (for :func:`~systems.trajopt.problem.circular_obstacle`, h = d^2 - r^2, so a
depth delta into a disc of radius r is h ~ -2 r delta).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from systems.trajopt.forward_jet import ForwardJet
from systems.trajopt.problem import TrajectoryProblem
from systems.trajopt.reference import Reference

PATH_TOLERANCE = 1e-6
"""Violations up to this (solver feasibility tolerance and rounding) are not reported as such."""

PATH_SAMPLES_PER_INTERVAL = 16


@dataclass(frozen=True)
class PathViolation:
    """The most negative value of one path-constraint component on one trajectory."""

    name: str
    value: float
    time: float
    on: str  # "reference" or "replay"

    @property
    def violation(self) -> float:
        return max(0.0, -self.value)


def dense_times(knots: np.ndarray, per_interval: int) -> np.ndarray:
    """Every knot and ``per_interval - 1`` equally spaced points inside each knot interval."""
    fractions = np.arange(per_interval) / per_interval
    inner = (knots[:-1, None] + np.diff(knots)[:, None] * fractions[None, :]).reshape(-1)
    return np.append(inner, knots[-1])


def _values(problem: TrajectoryProblem, states: np.ndarray, inputs: np.ndarray) -> np.ndarray:
    """h at every column: (components, K)."""
    return np.column_stack([problem.path_values(states[:, k], inputs[:, k])
                            for k in range(states.shape[1])])


def _names(problem: TrajectoryProblem) -> list[str]:
    return [f"{c.name}[{i}]" for c in problem.path_constraints for i in range(c.size)]


def path_violations(reference: Reference, problem: TrajectoryProblem,
                    replay_times: np.ndarray | None = None,
                    replay_states: np.ndarray | None = None,
                    samples_per_interval: int = PATH_SAMPLES_PER_INTERVAL,
                    ) -> tuple[PathViolation, ...]:
    """The most negative h of every component on the reference and on the replay (if given)."""
    if not problem.path_constraints:
        return ()
    names = _names(problem)
    times = dense_times(reference.times, samples_per_interval)
    # A held input takes the value of the interval a sample lies in (x(t) uses it there).
    inputs = reference.u(times)
    found = []
    trajectories = [("reference", times, reference.x(times))]
    if replay_states is not None:
        trajectories.append(("replay", replay_times, replay_states))
    for on, t, x in trajectories:
        u = inputs if on == "reference" else reference.u(t)
        values = _values(problem, x, u)
        for i, name in enumerate(names):
            k = int(np.argmin(values[i]))
            found.append(PathViolation(name, float(values[i, k]), float(t[k]), on))
    return tuple(found)


def worst_violation(violations: tuple[PathViolation, ...]) -> float:
    """The largest max(0, -h) among ``violations`` (0 when there are none)."""
    return max((v.violation for v in violations), default=0.0)


def path_jacobian(problem: TrajectoryProblem, X: np.ndarray, U: np.ndarray):
    """h (K, c) of every path-constraint component at K points X (K, n), U (K, m), with
    dh/dx (K, c, n) and dh/du (K, c, m), by forward-mode jets through the user's h."""
    K, n = X.shape
    m = U.shape[1]
    eye = np.eye(n + m)
    x = np.array([ForwardJet(X[:, i], np.tile(eye[i], (K, 1))) for i in range(n)], dtype=object)
    u = np.array([ForwardJet(U[:, j], np.tile(eye[n + j], (K, 1))) for j in range(m)],
                 dtype=object)
    values, gradients = [], []
    for constraint in problem.path_constraints:
        with np.errstate(invalid="ignore"):
            out = list(constraint.function(x, u))
        for component in out:
            if isinstance(component, ForwardJet):
                values.append(component.value)
                gradients.append(component.gradient)
            else:  # constant component
                values.append(np.full(K, float(component)))
                gradients.append(np.zeros((K, n + m)))
    H = np.stack(values, axis=1)
    G = np.stack(gradients, axis=1)
    return H, G[:, :, :n], G[:, :, n:]
