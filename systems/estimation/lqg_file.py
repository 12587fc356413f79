"""The LQG design's ``.npz`` file: the tracker's layout and the filter's, read field by field.

Layout (systems/fileformat.py, kind ``"lqg_tracker"``, version 1):

- the two-stage tracker's members (systems/lqr/tracker_file.py) under ``tracker__``;
- under ``kalman__``: the measurement C (p, n), V (p, p), ``sample_period`` (0 for a
  continuous measurement), ``noise_interval``, ``output_names`` (p,) (text); the process
  noise W (n, n) and ``process_interval``; the design's ``initial_estimate`` (n,), P0,
  t0, t_f, x_f (n,), u_f (m,), A_f (n, n), C_f (p, n), ``steady_gain`` (n, p),
  ``steady_covariance`` (n, n), ``covariance_times`` (T,), ``covariances`` (T, n, n); a
  continuous filter's L(t) as ``gain__breaks`` and ``gain__coefficients``, a sampled one's
  ``sample_times`` (K,) and ``sample_gains`` (K, n, p).

The header's identity is the plant's ``Plant.identity()`` (the tracker's). Only a linear
measurement y = C x + v is stored (a nonlinear h is code, not data).

On load n and m come from the tracker, p from C, and every other field must agree: shapes,
finiteness, V positive definite, W and P0 positive semidefinite, no zero row of C, positive
hold intervals, t0 < t_f, L(t) spanning [t0, t_f], sample times strictly increasing in
[t0, t_f), covariance times nondecreasing. Any violation is one
:class:`~systems.errors.FileFormatError` naming the file and the field.

This module reads and writes plain data (arrays, scalars, a PiecewisePolynomial, the
identity dict) and never imports the LQG types: ``LqgTracker.save`` and ``LqgTracker.load``
(systems/estimation/lqg.py) own the persistence.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from systems.errors import DimensionError, MatrixConditionError
from systems.fileformat import StoredArrays, load_arrays, save_arrays
from systems.lqr.piecewise import to_arrays
from systems.lqr.tracker_file import (
    read_trajectory,
    tracker_arrays,
    tracker_fields,
    tracker_members,
)
from systems.weights import validated_positive_definite, validated_positive_semidefinite

KIND = "lqg_tracker"
VERSION = 1
TRACKER = "tracker__"
KALMAN = "kalman__"
KALMAN_ARRAYS = {"C": 2, "V": 2, "W": 2, "initial_estimate": 1, "P0": 2, "x_f": 1, "u_f": 1,
                 "A_f": 2, "C_f": 2, "steady_gain": 2, "steady_covariance": 2,
                 "covariance_times": 1, "covariances": 3, "sample_times": 1, "sample_gains": 3}
KALMAN_SCALARS = ("sample_period", "noise_interval", "process_interval", "t0", "t_f")
MEMBERS = (tracker_members(TRACKER)
           | {KALMAN + name: ndim for name, ndim in KALMAN_ARRAYS.items()}
           | {KALMAN + name: 0 for name in KALMAN_SCALARS}
           | {KALMAN + "output_names": 1, KALMAN + "gain__breaks": 1,
              KALMAN + "gain__coefficients": 4})
"""The members of an LQG file and their numbers of dimensions (the only ones read)."""


def write_lqg_fields(path: str | Path, tracker: Mapping[str, object],
                     kalman: Mapping[str, object], identity: Mapping) -> Path:
    """Write an LQG design to ``path`` (``.npz`` appended when missing); returns the path.

    ``tracker`` maps the names of ``systems.lqr.tracker_file.tracker_arrays`` to values;
    ``kalman`` every name of KALMAN_ARRAYS and KALMAN_SCALARS, ``"output_names"`` and
    ``"gain_trajectory"`` (a PiecewisePolynomial, or None when sampled).
    """
    data = tracker_arrays(tracker, TRACKER)
    for name in KALMAN_ARRAYS:
        data[KALMAN + name] = np.asarray(kalman[name], dtype=float)
    for name in KALMAN_SCALARS:
        data[KALMAN + name] = np.float64(kalman[name])
    data[KALMAN + "output_names"] = np.array([str(n) for n in kalman["output_names"]])
    if kalman["gain_trajectory"] is not None:
        breaks, coefficients = to_arrays(kalman["gain_trajectory"])
        data[KALMAN + "gain__breaks"], data[KALMAN + "gain__coefficients"] = breaks, coefficients
    return save_arrays(path, KIND, VERSION, data, identity)


def read_lqg_fields(path: str | Path) -> tuple[dict, dict, dict]:
    """(tracker fields, kalman fields, identity) stored in ``path``, every field checked
    (module docstring); FileFormatError otherwise. The kalman fields are those
    :func:`write_lqg_fields` takes, ``sample_period`` None for a continuous measurement."""
    stored = load_arrays(path, KIND, (VERSION,), MEMBERS)
    tracker = tracker_fields(stored, TRACKER)
    n, m = tracker["x_f"].size, tracker["u_f"].size
    kalman = _measurement_and_noise(stored, n)
    p = kalman["C"].shape[0]
    t0, t_f = stored.real(KALMAN + "t0"), stored.real(KALMAN + "t_f")
    if not t0 < t_f:
        raise stored.error(KALMAN + "t_f", f"is {t_f}, not after t0 = {t0}")
    kalman.update(t0=t0, t_f=t_f)
    shapes = {"initial_estimate": (n,), "P0": (n, n), "x_f": (n,), "u_f": (m,), "A_f": (n, n),
              "C_f": (p, n), "steady_gain": (n, p), "steady_covariance": (n, n)}
    for name, shape in shapes.items():
        kalman[name] = stored.array(KALMAN + name, shape=shape)
    kalman["P0"] = _matrix(stored, "P0", kalman["P0"], validated_positive_semidefinite)
    kalman.update(_covariances(stored, n))
    kalman.update(_gains(stored, kalman["sample_period"], n, p, t0, t_f))
    return tracker, kalman, dict(stored.identity)


def _measurement_and_noise(stored: StoredArrays, n: int) -> dict:
    C = stored.array(KALMAN + "C", shape=(None, n))
    p = C.shape[0]
    if p == 0 or np.any(np.all(C == 0, axis=1)):
        raise stored.error(KALMAN + "C", "has a zero row (or none)")
    V = _matrix(stored, "V", stored.array(KALMAN + "V", shape=(p, p)),
                validated_positive_definite)
    W = _matrix(stored, "W", stored.array(KALMAN + "W", shape=(n, n)),
                validated_positive_semidefinite)
    names = stored.array(KALMAN + "output_names", kind="U", shape=(p,))
    period = stored.real(KALMAN + "sample_period", lower=0.0)
    return {"C": C, "V": V, "W": W, "output_names": tuple(str(x) for x in names),
            "sample_period": period if period > 0 else None,
            "noise_interval": stored.real(KALMAN + "noise_interval", positive=True),
            "process_interval": stored.real(KALMAN + "process_interval", positive=True)}


def _matrix(stored: StoredArrays, name: str, value: np.ndarray, check) -> np.ndarray:
    try:
        return check(value, value.shape[0], name)
    except (MatrixConditionError, DimensionError) as error:
        raise stored.error(KALMAN + name, f"is not a valid weight ({error})") from None


def _covariances(stored: StoredArrays, n: int) -> dict:
    times = stored.array(KALMAN + "covariance_times", ndim=1)
    if times.size == 0 or np.any(np.diff(times) < 0):
        raise stored.error(KALMAN + "covariance_times", "must hold >= 1 nondecreasing times")
    covariances = stored.array(KALMAN + "covariances", shape=(times.size, n, n))
    return {"covariance_times": times, "covariances": covariances}


def _gains(stored: StoredArrays, period, n: int, p: int, t0: float, t_f: float) -> dict:
    if period is None:
        gain = read_trajectory(stored, KALMAN + "gain", (n, p), t0, t_f, "filter")
        return {"gain_trajectory": gain, "sample_times": np.zeros(0),
                "sample_gains": np.zeros((0, n, p))}
    times = stored.array(KALMAN + "sample_times", ndim=1)
    if np.any(np.diff(times) <= 0) or (times.size and (times[0] < t0 or times[-1] >= t_f)):
        raise stored.error(KALMAN + "sample_times",
                           f"must rise strictly inside [t0, t_f) = [{t0}, {t_f})")
    gains = stored.array(KALMAN + "sample_gains", shape=(times.size, n, p))
    return {"gain_trajectory": None, "sample_times": times, "sample_gains": gains}
