"""The result of trajectory optimization: a reference x_ref(t), u_ref(t) with its diagnostics.

Persistence follows the one pattern of systems/fileformat.py: this module owns ``save`` and
``load`` (the layout is short, so there is no ``reference_file.py``). The file (kind
``"reference"``, version 1) holds every dataclass field but ``plant_identity`` as an array
(text fields as 0-d strings), and the plant's ``Plant.identity()`` in its header; on load each
field is checked on its own (shape, range, allowed words), then all together by
``Reference.__post_init__``, and any violation is one FileFormatError naming the file and field.
"""

from __future__ import annotations

import dataclasses
import numbers
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from systems.errors import DimensionError, ParameterError, ParameterTypeError
from systems.fileformat import check_identity, load_arrays, save_arrays
from systems.validation import finite_array, integer, one_of, real

INPUT_INTERPOLATIONS = ("zoh", "foh", "quadratic")
"""u_ref between knots: zero-order hold (shooting), first-order hold (collocation), or the
quadratic through each three knots t_2j, t_2j+1, t_2j+2 (odd count; Hermite-Simpson with
midpoint inputs, whose odd knots are the segment midpoints)."""

QUALITIES = ("solved", "acceptable", "failed")
"""Quality verdicts, best first (see systems.trajopt.quality); "" means not assessed."""

FILE_KIND = "reference"
FORMAT_VERSION = 1

_TEXT_FIELDS = ("input_interpolation", "method", "solver", "status", "quality",
                "quality_detail")
_DIAGNOSTICS = ("cost", "build_s", "solve_s", "max_defect", "replay_final_error",
                "replay_max_deviation", "replay_tolerance", "path_violation", "evaluation_s")
FILE_MEMBERS = {"times": 1, "states": 2, "state_derivatives": 2, "inputs": 2, "goal": 1,
                "left_state_derivatives": 2, "iterations": 0, "num_segments": 0,
                "evaluations": 0} | dict.fromkeys(_TEXT_FIELDS + _DIAGNOSTICS, 0)
"""The members of a reference file and their numbers of dimensions (the only ones read)."""


def _diagnostic(value, name: str) -> float:
    """A diagnostic figure: a real number, NaN meaning "not measured"."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real | np.ndarray):
        raise ParameterTypeError(f"{name} must be a real number, got {value!r}")
    number = float(value)
    return number if np.isnan(number) else real(number, name, allow_inf=True)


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

    ``quality`` is the verdict of :mod:`systems.trajopt.quality` ("solved",
    "acceptable", "failed"; "" for a reference not produced by a solve), with
    the reasons in ``quality_detail``, the replay tolerance it used in
    ``replay_tolerance`` and the largest path-constraint violation found on a
    dense sampling in ``path_violation`` (NaN without path constraints).
    ``num_segments`` is the N of the transcription (0 if unknown) and
    ``plant_identity`` the ``Plant.identity()`` of the plant it was solved
    for ({} if unknown), checked by :meth:`check_plant` and on load.
    ``evaluations`` and ``evaluation_s`` count the calls of, and the time
    spent in, the transcription's Python callbacks during the solve (the
    rest of ``solve_s`` is the NLP solver and Drake; -1 / NaN when unknown).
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
    quality: str = ""
    quality_detail: str = ""
    replay_tolerance: float = float("nan")
    path_violation: float = float("nan")
    num_segments: int = 0
    plant_identity: dict = field(default_factory=dict)
    evaluations: int = -1
    evaluation_s: float = float("nan")

    def __post_init__(self):
        t = finite_array(self.times, "Reference.times")
        if t.ndim != 1 or t.size < 2:
            raise DimensionError(f"Reference.times must be 1-D with >= 2 knots, got {t.shape}")
        if np.any(np.diff(t) <= 0):
            raise ParameterError("Reference.times must be strictly increasing")
        x = finite_array(self.states, "Reference.states")
        xd = finite_array(self.state_derivatives, "Reference.state_derivatives")
        u = finite_array(self.inputs, "Reference.inputs")
        if x.ndim != 2 or x.shape[1] != t.size or xd.shape != x.shape:
            raise DimensionError(
                f"Reference.states and state_derivatives must be (n, {t.size}); got {x.shape}"
                f" and {xd.shape}"
            )
        if u.ndim != 2 or u.shape[1] != t.size:
            raise DimensionError(f"Reference.inputs must be (m, {t.size}), got {u.shape}")
        one_of(self.input_interpolation, "Reference.input_interpolation", INPUT_INTERPOLATIONS)
        if self.input_interpolation == "quadratic" and t.size % 2 == 0:
            raise DimensionError(f"Reference: a quadratic input needs an odd number of knots "
                                 f"(segment ends and midpoints), got {t.size}")
        left = finite_array(self.left_state_derivatives, "Reference.left_state_derivatives")
        if left.size == 0:
            left = np.zeros((0, 0))
        elif left.shape != x.shape:
            raise DimensionError(
                f"Reference.left_state_derivatives must be empty or {x.shape}, got {left.shape}"
            )
        goal = finite_array(self.goal, "Reference.goal").reshape(-1)
        if goal.size not in (0, x.shape[0]):
            raise DimensionError(f"Reference.goal must be empty or ({x.shape[0]},), got "
                                 f"{goal.shape}")
        for name in _TEXT_FIELDS:
            if not isinstance(getattr(self, name), str):
                raise ParameterTypeError(f"Reference.{name} must be a str, got "
                                         f"{getattr(self, name)!r}")
        if self.quality not in QUALITIES + ("",):
            raise ParameterError(f"Reference.quality must be one of {QUALITIES} or '', got "
                                 f"{self.quality!r}")
        if not isinstance(self.plant_identity, Mapping):
            raise ParameterTypeError(f"Reference.plant_identity must be a dict, got "
                                     f"{type(self.plant_identity).__name__}")
        values = {"times": t, "states": x, "state_derivatives": xd, "inputs": u,
                  "left_state_derivatives": left, "goal": goal,
                  "iterations": integer(self.iterations, "Reference.iterations", lower=-1),
                  "num_segments": integer(self.num_segments, "Reference.num_segments", lower=0),
                  "evaluations": integer(self.evaluations, "Reference.evaluations", lower=-1),
                  "plant_identity": dict(self.plant_identity)}
        values |= {name: _diagnostic(getattr(self, name), f"Reference.{name}")
                   for name in _DIAGNOSTICS}
        for name, value in values.items():
            object.__setattr__(self, name, value)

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
        """u_ref as a Drake PiecewisePolynomial (zero- or first-order hold, or quadratic)."""
        if self.input_interpolation == "zoh":
            return PiecewisePolynomial.ZeroOrderHold(self.times, self.inputs)
        if self.input_interpolation == "quadratic":
            whole = None
            for j in range(0, self.times.size - 1, 2):
                piece = PiecewisePolynomial.LagrangeInterpolatingPolynomial(
                    self.times[j:j + 3], self.inputs[:, j:j + 3])
                if whole is None:
                    whole = piece
                else:
                    whole.ConcatenateInTime(piece)
            return whole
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
        """Write ``.npz`` (plain arrays, no pickle), kind "reference", with the plant identity.

        Raises
        ------
        ParameterError
            An empty ``plant_identity`` (a reference built by hand): the file
            would bind to any plant, so it is refused; set ``plant_identity``
            to the ``Plant.identity()`` of the plant it is for.
        """
        arrays = {f.name: np.asarray(getattr(self, f.name)) for f in dataclasses.fields(self)
                  if f.name != "plant_identity"}
        return save_arrays(path, FILE_KIND, FORMAT_VERSION, arrays, self.plant_identity)

    @classmethod
    def load(cls, path: str | Path, plant=None, allow_identity_mismatch: bool = False
             ) -> Reference:
        """Read a file written by :meth:`save`; every field is checked.

        With ``plant`` the stored identity must match ``plant.identity()``
        (:meth:`check_plant`).

        Raises
        ------
        FileFormatError
            Unreadable file, another kind or version, a missing or invalid field
            (naming the file and the field).
        IdentityMismatchError
            The reference was made for another plant.
        """
        stored = load_arrays(path, FILE_KIND, (FORMAT_VERSION,), FILE_MEMBERS)
        times = stored.array("times", ndim=1)
        K = times.size
        values = {
            "times": times,
            "states": stored.array("states", ndim=2, shape=(None, K)),
            "inputs": stored.array("inputs", ndim=2, shape=(None, K)),
            "goal": stored.array("goal", ndim=1),
            "left_state_derivatives": stored.array("left_state_derivatives", ndim=2),
            "iterations": stored.integer("iterations", lower=-1),
            "num_segments": stored.integer("num_segments", lower=0),
            "evaluations": stored.integer("evaluations", lower=-1),
        }
        n = values["states"].shape[0]
        values["state_derivatives"] = stored.array("state_derivatives", shape=(n, K))
        values["input_interpolation"] = stored.text("input_interpolation", INPUT_INTERPOLATIONS)
        values["quality"] = stored.text("quality", QUALITIES + ("",))
        for name in ("method", "solver", "status", "quality_detail"):
            values[name] = stored.text(name)
        for name in _DIAGNOSTICS:
            values[name] = stored.real(name, finite=False)
        try:
            reference = cls(**values, plant_identity=stored.identity)
        except (ParameterError, DimensionError) as error:
            raise stored.error("(fields together)", f"are inconsistent: {error}") from None
        if plant is not None:
            reference.check_plant(plant, allow_identity_mismatch)
        return reference

    def check_plant(self, plant, allow_mismatch: bool = False) -> None:
        """Refuse a plant other than the one this reference was solved for.

        Checks n and m, and the stored ``plant_identity`` (name, names, bounds,
        a hash of the dynamics) against ``plant.identity()``; a reference with
        no identity (built by hand) is checked on n and m only.

        Raises
        ------
        DimensionError, IdentityMismatchError
        """
        if self.num_states != plant.n or self.num_inputs != plant.m:
            raise DimensionError(
                f"reference has n = {self.num_states}, m = {self.num_inputs} but {plant.name} "
                f"has n = {plant.n}, m = {plant.m}; use a reference of this plant")
        check_identity(plant.identity(), self.plant_identity, "Reference", allow_mismatch)


def _sample(trajectory: PiecewisePolynomial, t, t0: float, t_f: float) -> np.ndarray:
    if np.ndim(t) == 0:
        return trajectory.value(float(np.clip(real(t, "Reference time t"), t0, t_f))).reshape(-1)
    ts = np.clip(finite_array(t, "Reference times t", shape=(None,)), t0, t_f)
    return np.column_stack([trajectory.value(ti).reshape(-1) for ti in ts])
