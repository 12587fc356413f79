"""The one check every design that takes a reference runs first: no failed reference silently.

A design along a reference (the two-stage tracker, the Kalman filter and LQG, the MPC and
the funnel through the tracker, the ABCD tube, the region-of-attraction estimate) calls
:func:`check_reference_quality` with the reference's ``quality`` (systems/trajopt/quality.py):

- "solved", or "" (a reference built by hand, never assessed): nothing happens;
- "acceptable": a logged warning and a :class:`~systems.errors.ReferenceQualityWarning`;
- "failed": a :class:`~systems.errors.FailedReferenceError`, unless the caller passes
  ``allow_failed_reference=True`` (then the same warning as "acceptable").

The message names the design, gives the reference's reasons (the replay error
:math:`|x(t_f) - x_g|_2` against its tolerance, the solver's exit) and what to try: more
segments (``refine_mesh``), another method, or a multi-start (``solve_trajectory(...,
multistart=MultiStartOptions())``).
"""

from __future__ import annotations

import logging
import warnings

from systems.errors import FailedReferenceError, ParameterTypeError, ReferenceQualityWarning
from systems.trajopt.reference import Reference

_log = logging.getLogger(__name__)

ALLOW_FLAG = "allow_failed_reference"
"""The one keyword every design takes to use a failed reference knowingly."""

REMEDY = ("try more segments (refine_mesh, or a larger TrajectoryProblem.num_segments), "
          "another method (OrthogonalCollocationOptions, MultipleShootingOptions), or a "
          "multi-start (solve_trajectory(..., multistart=MultiStartOptions()))")
"""What to try, in every message of this module."""


def reference_reason(reference: Reference) -> str:
    """Why a reference is not "solved": the replay error against its tolerance and the
    reference's own quality detail."""
    others = [part for part in reference.quality_detail.split("; ")
              if part and not part.startswith(("replay", "refine the mesh"))]
    return (f"replay |x(t_f) - goal| = {reference.replay_final_error:.3g} against a tolerance "
            f"of {reference.replay_tolerance:.3g}" + "".join(f"; {part}" for part in others))


def check_reference_quality(reference: Reference, where: str,
                            allow_failed_reference: bool = False) -> None:
    """Warn on an "acceptable" reference, refuse a "failed" one (module docstring).

    Parameters
    ----------
    reference : Reference
    where : str
        The design's name, first in every message.
    allow_failed_reference : bool
        Use a failed reference anyway, with a warning.

    Raises
    ------
    FailedReferenceError
        ``reference.quality`` is "failed" and ``allow_failed_reference`` is False.
    """
    check_quality(reference.quality, reference_reason(reference), where, allow_failed_reference)


def check_quality(quality: str, reason: str, where: str,
                  allow_failed_reference: bool = False) -> None:
    """:func:`check_reference_quality` on a quality word and its reason (e.g. the ones a
    tracker records of the reference it was designed along)."""
    if not isinstance(allow_failed_reference, bool):
        raise ParameterTypeError(f"{where}: {ALLOW_FLAG} must be True or False, got "
                                 f"{allow_failed_reference!r}")
    if quality == "failed" and not allow_failed_reference:
        raise FailedReferenceError(
            f"{where}: the reference's quality is 'failed': {reason}. A design along it "
            f"would track a path the plant does not follow; {REMEDY}; or pass "
            f"{ALLOW_FLAG}=True to use it anyway", quality_detail=reason)
    if quality in ("acceptable", "failed"):
        message = (f"{where}: the reference's quality is {quality!r}"
                   + (f" (used because {ALLOW_FLAG}=True)" if quality == "failed" else "")
                   + f": {reason}; to improve it, {REMEDY}")
        _log.warning("%s", message)
        warnings.warn(message, ReferenceQualityWarning, stacklevel=3)
