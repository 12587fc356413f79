"""The result of trajectory optimization: a reference x_ref(t), u_ref(t) with its diagnostics."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from systems.errors import DimensionError, ParameterError

INPUT_INTERPOLATIONS = ("zoh", "foh")
"""u_ref between knots: zero-order hold (shooting) or first-order hold (collocation)."""


@dataclass(frozen=True)
class Reference:
    """An open-loop reference trajectory, as plain saveable data.

    The state is a cubic Hermite spline through (t_k, x_k, xdot_k); the input
    is held (``"zoh"``: u_k on [t_k, t_{k+1})) or linearly interpolated
    (``"foh"``). Knot arrays are (n, K) and (m, K), Drake's layout.

    With a held input the slope of x jumps at a knot where u jumps;
    ``left_state_derivatives`` then holds the slope arriving from the left
    (f(x_k, u_{k-1})), used at the right end of each knot interval. An empty
    array (the default) means the slope is continuous.

    Diagnostics are filled in by the method that produced the reference:
    ``max_defect`` is the largest violated dynamics constraint of the NLP, and
    the replay errors come from simulating the plant open-loop under u_ref
    with a tight-tolerance integrator: ``replay_final_error`` =
    |x(t_f) - goal|_2, ``replay_max_deviation`` = max_t |x(t) - x_ref(t)|_2.
    """

    times: np.ndarray
    states: np.ndarray
    state_derivatives: np.ndarray
    inputs: np.ndarray
    input_interpolation: str = "foh"
    method: str = ""
    solver: str = ""
    status: str = ""
    iterations: int = -1
    cost: float = float("nan")
    build_s: float = float("nan")
    solve_s: float = float("nan")
    max_defect: float = float("nan")
    replay_final_error: float = float("nan")
    replay_max_deviation: float = float("nan")
    goal: np.ndarray = field(default_factory=lambda: np.zeros(0))
    left_state_derivatives: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    def __post_init__(self):
        t = np.asarray(self.times, dtype=float)
        x = np.asarray(self.states, dtype=float)
        xd = np.asarray(self.state_derivatives, dtype=float)
        u = np.asarray(self.inputs, dtype=float)
        if t.ndim != 1 or t.size < 2:
            raise DimensionError(f"Reference.times must be 1-D with >= 2 knots, got {t.shape}")
        if np.any(np.diff(t) <= 0):
            raise ParameterError("Reference.times must be strictly increasing")
        if x.ndim != 2 or x.shape[1] != t.size or xd.shape != x.shape:
            raise DimensionError(
                f"Reference.states and state_derivatives must be (n, {t.size}); got {x.shape}"
                f" and {xd.shape}"
            )
        if u.ndim != 2 or u.shape[1] != t.size:
            raise DimensionError(f"Reference.inputs must be (m, {t.size}), got {u.shape}")
        if self.input_interpolation not in INPUT_INTERPOLATIONS:
            raise ParameterError(
                f"Reference.input_interpolation must be one of {INPUT_INTERPOLATIONS}, got "
                f"{self.input_interpolation!r}"
            )
        left = np.asarray(self.left_state_derivatives, dtype=float)
        if left.size == 0:
            left = np.zeros((0, 0))
        elif left.shape != x.shape:
            raise DimensionError(
                f"Reference.left_state_derivatives must be empty or {x.shape}, got {left.shape}"
            )
        for name, value in (("times", t), ("states", x), ("state_derivatives", xd), ("inputs", u),
                            ("left_state_derivatives", left)):
            object.__setattr__(self, name, value)
        object.__setattr__(self, "goal", np.asarray(self.goal, dtype=float).reshape(-1))

    # -- the trajectories ---------------------------------------------------------

    @property
    def t0(self) -> float:
        return float(self.times[0])

    @property
    def t_f(self) -> float:
        return float(self.times[-1])

    @property
    def num_states(self) -> int:
        return int(self.states.shape[0])

    @property
    def num_inputs(self) -> int:
        return int(self.inputs.shape[0])

    @property
    def has_slope_jumps(self) -> bool:
        return self.left_state_derivatives.size > 0

    def state_trajectory(self) -> PiecewisePolynomial:
        """x_ref as a Drake cubic Hermite PiecewisePolynomial.

        With ``left_state_derivatives`` each knot interval is its own cubic
        Hermite piece (right slope at its start, left slope at its end), the
        pieces joined by ``ConcatenateInTime``.
        """
        if not self.has_slope_jumps:
            return PiecewisePolynomial.CubicHermite(self.times, self.states,
                                                    self.state_derivatives)
        whole = None
        for k in range(self.times.size - 1):
            piece = PiecewisePolynomial.CubicHermite(
                self.times[k:k + 2], self.states[:, k:k + 2],
                np.column_stack([self.state_derivatives[:, k],
                                 self.left_state_derivatives[:, k + 1]]))
            if whole is None:
                whole = piece
            else:
                whole.ConcatenateInTime(piece)
        return whole

    def input_trajectory(self) -> PiecewisePolynomial:
        """u_ref as a Drake PiecewisePolynomial (zero- or first-order hold)."""
        if self.input_interpolation == "zoh":
            return PiecewisePolynomial.ZeroOrderHold(self.times, self.inputs)
        return PiecewisePolynomial.FirstOrderHold(self.times, self.inputs)

    def x(self, t) -> np.ndarray:
        """x_ref(t), shape (n,) for scalar t or (n, len(t)); t is clamped to [t0, t_f]."""
        return _sample(self.state_trajectory(), t, self.t0, self.t_f)

    def u(self, t) -> np.ndarray:
        """u_ref(t), shape (m,) for scalar t or (m, len(t)); t is clamped to [t0, t_f]."""
        return _sample(self.input_trajectory(), t, self.t0, self.t_f)

    @property
    def x_final(self) -> np.ndarray:
        return self.states[:, -1].copy()

    @property
    def u_final(self) -> np.ndarray:
        return self.inputs[:, -1].copy()

    def with_diagnostics(self, **values) -> Reference:
        """A copy with some diagnostic fields replaced (unknown names raise)."""
        return dataclasses.replace(self, **values)

    # -- persistence --------------------------------------------------------------

    def save(self, path: str | Path) -> Path:
        """Write to ``.npz`` (plain arrays, no pickle)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        data = {f.name: np.asarray(getattr(self, f.name)) for f in dataclasses.fields(self)}
        np.savez(path, **data)
        return path if path.suffix == ".npz" else path.with_suffix(path.suffix + ".npz")

    @classmethod
    def load(cls, path: str | Path) -> Reference:
        with np.load(Path(path), allow_pickle=False) as data:
            values = {}
            for f in dataclasses.fields(cls):
                if f.name == "left_state_derivatives" and f.name not in data:
                    continue  # written before the field existed: continuous slopes
                if f.name not in data:
                    raise ParameterError(f"Reference.load: {path} has no field {f.name!r}")
                values[f.name] = data[f.name]
        for name in ("input_interpolation", "method", "solver", "status"):
            values[name] = str(values[name])
        values["iterations"] = int(values["iterations"])
        for name in ("cost", "build_s", "solve_s", "max_defect"):
            values[name] = float(values[name])
        values["replay_final_error"] = float(values["replay_final_error"])
        values["replay_max_deviation"] = float(values["replay_max_deviation"])
        return cls(**values)


def _sample(trajectory: PiecewisePolynomial, t, t0: float, t_f: float) -> np.ndarray:
    if np.ndim(t) == 0:
        return trajectory.value(float(np.clip(t, t0, t_f))).reshape(-1)
    ts = np.clip(np.asarray(t, dtype=float), t0, t_f)
    return np.column_stack([trajectory.value(ti).reshape(-1) for ti in ts])
