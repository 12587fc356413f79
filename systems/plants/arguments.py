"""Argument checks of a Plant's methods: points, batches of points, names, parameters.

Each raises a typed error naming the argument, what it got and what it needs
(:mod:`systems.validation` underneath).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import numpy as np

from systems.errors import DimensionError, ParameterError
from systems.validation import finite_array, positive_real


def as_vector(value, size: int, name: str) -> np.ndarray:
    """One point: a finite float vector of shape (size,)."""
    return finite_array(value, name, shape=(size,))


def as_batch(value, size: int, name: str) -> np.ndarray:
    """N points: a float array (N, size); (N,) is accepted for size 1."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 1 and size == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[1] != size:
        raise DimensionError(f"{name} must have shape (N, {size}), got {a.shape}")
    return a


def input_batch(U, count: int, m: int) -> np.ndarray:
    """Inputs for ``count`` points: one row per point (count, m), or one input (m,) for all."""
    U = np.asarray(U, dtype=float)
    if U.shape == (m,):
        return np.broadcast_to(U, (count, m))
    if U.ndim == 1 and m == 1 and U.shape[0] == count:
        return U[:, None]
    if U.shape == (count, m):
        return U
    if U.ndim == 2 and U.shape[1] == m:
        raise DimensionError(f"X has {count} rows but U has {U.shape[0]}")
    raise DimensionError(f"U must have shape ({count}, {m}) (one row per point of X) or ({m},) "
                         f"(one input for all points), got {U.shape}")


def limit(value, name: str, unit: str) -> float:
    """An input limit of a shipped plant: a float > 0 in ``unit``; inf (no limit) is allowed,
    NaN, zero, negative numbers and strings are not (ParameterError naming ``name``)."""
    return positive_real(value, name, fix=f"give a bound > 0 in {unit} (inf: no bound)",
                         allow_inf=True)


def names(value, name: str, owner: str) -> tuple[str, ...]:
    """Distinct non-empty strings, e.g. state names; a bare string is refused."""
    if isinstance(value, str) or not isinstance(value, Sequence):
        raise ParameterError(f"{owner}: {name} must be a sequence of strings (e.g. "
                             f"('theta', 'theta_dot')), got {value!r}")
    entries = tuple(value)
    for entry in entries:
        if not isinstance(entry, str) or not entry:
            raise ParameterError(f"{owner}: {name} must hold non-empty strings, got {entry!r}")
    repeated = sorted({entry for entry in entries if entries.count(entry) > 1})
    if repeated:
        raise ParameterError(f"{owner}: {name} repeats {repeated}; give each a distinct name")
    return entries


def parameters_from_mapping(parameter_class: type, values: Mapping[str, float]):
    """Build a parameter dataclass from a mapping, naming unknown keys.

    ``PendulumParameters(**d)`` would fail with a bare TypeError; this says
    which names are unknown and which are valid.
    """
    valid = [f.name for f in dataclasses.fields(parameter_class)]
    unknown = sorted(set(values) - set(valid))
    if unknown:
        raise ParameterError(
            f"{parameter_class.__name__}: unknown parameter(s) {unknown}; valid names are {valid}"
        )
    return parameter_class(**dict(values))
