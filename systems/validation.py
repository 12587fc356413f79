"""Argument checks for every public boundary: one place that says what a value must be.

Each function returns the value converted (a Python ``float`` or ``int``, a
float ``ndarray``) or raises a typed error that names the argument, the value
received and what is expected:

- :class:`~systems.errors.ParameterTypeError` (a ``TypeError`` and a
  ``ValueError``) for the wrong type: a string, ``None`` or a bool where a
  number is expected, a non-integral float where an integer is;
- :class:`~systems.errors.ParameterError` for a value out of range, NaN or inf;
- :class:`~systems.errors.DimensionError` for an array of the wrong shape.

NaN fails every comparison, so a check written ``if x < 0: raise`` lets NaN
through; these checks are written so that it cannot pass.

>>> positive_real(0.01, "AbstractionOptions.tau")
0.01
>>> positive_integer(2.7, "AbstractionOptions.substeps")
Traceback (most recent call last):
...
systems.errors.ParameterTypeError: AbstractionOptions.substeps must be an integer, got 2.7 (float)
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence

import numpy as np

from systems.errors import DimensionError, ParameterError, ParameterTypeError


def _describe(value) -> str:
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{text} ({type(value).__name__})"


def _with_fix(message: str, fix: str) -> str:
    return f"{message}; {fix}" if fix else message


def real(value, name: str, *, lower: float | None = None, upper: float | None = None,
         lower_open: bool = False, upper_open: bool = False, allow_inf: bool = False,
         fix: str = "") -> float:
    """``value`` as a float, finite (unless ``allow_inf``) and within the given bounds.

    Parameters
    ----------
    value : real number (int, float, numpy scalar; not bool, not str)
    name : str
        The argument's name as the user wrote it, e.g. ``"MonteCarloOptions.accuracy"``.
    lower, upper : float, optional
        Bounds, inclusive unless ``lower_open`` / ``upper_open``.
    allow_inf : bool
        Accept +-inf (NaN is never accepted).
    fix : str
        What to do instead, appended to the message.
    """
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf":
            value = value.item()
        else:
            raise ParameterTypeError(_with_fix(
                f"{name} must be a real number, got {_describe(value)}", fix))
    number = float(value)
    if np.isnan(number) or (np.isinf(number) and not allow_inf):
        kind = "a finite real number" if not allow_inf else "a real number (not NaN)"
        raise ParameterError(_with_fix(f"{name} must be {kind}, got {number}", fix))
    if lower is not None and (number <= lower if lower_open else number < lower):
        relation = ">" if lower_open else ">="
        raise ParameterError(_with_fix(f"{name} must be {relation} {lower}, got {number}", fix))
    if upper is not None and (number >= upper if upper_open else number > upper):
        relation = "<" if upper_open else "<="
        raise ParameterError(_with_fix(f"{name} must be {relation} {upper}, got {number}", fix))
    return number


def positive_real(value, name: str, fix: str = "", allow_inf: bool = False) -> float:
    """A finite float > 0 (e.g. a sampling time, a tolerance)."""
    return real(value, name, lower=0.0, lower_open=True, allow_inf=allow_inf, fix=fix)


def nonnegative_real(value, name: str, fix: str = "") -> float:
    """A finite float >= 0."""
    return real(value, name, lower=0.0, fix=fix)


def integer(value, name: str, *, lower: int | None = None, upper: int | None = None,
            fix: str = "") -> int:
    """``value`` as an int; integral floats (2.0) are accepted, 2.7, bools and strings are not."""
    if isinstance(value, bool | np.bool_):
        raise ParameterTypeError(_with_fix(f"{name} must be an integer, got {_describe(value)}",
                                           fix))
    if isinstance(value, numbers.Integral):
        number = int(value)
    elif isinstance(value, numbers.Real) and np.isfinite(float(value)) \
            and float(value) == int(float(value)):
        number = int(float(value))
    else:
        raise ParameterTypeError(_with_fix(f"{name} must be an integer, got {_describe(value)}",
                                           fix))
    if lower is not None and number < lower:
        raise ParameterError(_with_fix(f"{name} must be >= {lower}, got {number}", fix))
    if upper is not None and number > upper:
        raise ParameterError(_with_fix(f"{name} must be <= {upper}, got {number}", fix))
    return number


def positive_integer(value, name: str, upper: int | None = None, fix: str = "") -> int:
    """An int >= 1 (a count of substeps, segments, workers...)."""
    return integer(value, name, lower=1, upper=upper, fix=fix)


def real_array(value, name: str, fix: str = "") -> np.ndarray:
    """``value`` as a float ndarray (a copy) of any shape, NaN and inf included.

    Strings (also numeric ones such as "10"), bools, ragged lists and object
    arrays of anything but real numbers raise ParameterTypeError.
    """
    try:
        raw = np.asarray(value) if not isinstance(value, np.ndarray) else value
    except (TypeError, ValueError) as error:  # e.g. a ragged list
        raise ParameterTypeError(_with_fix(
            f"{name} must be an array of real numbers, got {_describe(value)} ({error})",
            fix)) from None
    if raw.dtype.kind in "USOb" and not (raw.dtype.kind == "O" and _all_real(raw)):
        # np.array("10", dtype=float) would quietly accept a numeric string.
        raise ParameterTypeError(_with_fix(
            f"{name} must be an array of real numbers, got {_describe(value)}", fix))
    try:
        return np.array(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise ParameterTypeError(_with_fix(
            f"{name} must be an array of real numbers, got {_describe(value)} ({error})",
            fix)) from None


def finite_array(value, name: str, shape: Sequence[int | None] | None = None,
                 allow_inf: bool = False, fix: str = "") -> np.ndarray:
    """``value`` as a float ndarray (a copy), with no NaN (nor inf unless ``allow_inf``).

    ``shape`` entries that are None match any length; a scalar is accepted
    for shape ``(1,)``. Strings and object arrays raise ParameterTypeError
    (:func:`real_array`).
    """
    array = real_array(value, name, fix)
    if shape is not None:
        expected = tuple(shape)
        if array.ndim == 0 and len(expected) == 1 and expected[0] in (1, None):
            array = array.reshape(1)
        if array.ndim != len(expected) or any(
                e is not None and s != e for s, e in zip(array.shape, expected, strict=True)):
            wanted = "(" + ", ".join("N" if e is None else str(e) for e in expected) + \
                ("," if len(expected) == 1 else "") + ")"
            raise DimensionError(_with_fix(
                f"{name} must have shape {wanted}, got {array.shape}", fix))
    bad = np.isnan(array) if allow_inf else ~np.isfinite(array)
    if np.any(bad):
        what = "NaN" if allow_inf else "NaN or inf"
        if array.ndim == 0:
            raise ParameterError(_with_fix(f"{name} must not be {what}, got {array.item()}", fix))
        where = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ParameterError(_with_fix(
            f"{name} must not contain {what}; entry {where if len(where) > 1 else where[0]} is "
            f"{array[where]}", fix))
    return array


def _all_real(array: np.ndarray) -> bool:
    """True if every entry of an object array is a real number (not bool, not str)."""
    return all(isinstance(v, numbers.Real) and not isinstance(v, bool | np.bool_)
               for v in array.reshape(-1))


def one_of(value, name: str, choices: Sequence[str]) -> str:
    """``value`` if it is one of ``choices`` (strings), else a ParameterError listing them."""
    if not isinstance(value, str):
        raise ParameterTypeError(f"{name} must be one of {tuple(choices)}, got {_describe(value)}")
    if value not in choices:
        raise ParameterError(f"{name} must be one of {tuple(choices)}, got {value!r}")
    return value


def instance_of(value, name: str, kind: type | tuple[type, ...], fix: str = ""):
    """``value`` if it is an instance of ``kind``, else a ParameterTypeError naming both."""
    if not isinstance(value, kind):
        names = (kind.__name__ if isinstance(kind, type)
                 else " or ".join(k.__name__ for k in kind))
        raise ParameterTypeError(_with_fix(
            f"{name} must be a {names}, got {_describe(value)}", fix))
    return value
