r"""A hand-written growth bound L(u) set beside the derived one on a few boxes.

A hand-written L(u) (eq. 4.1.16) is trusted by the abstraction: if it is too
small, the abstraction misses successors and the controller's guarantee is
void, with nothing to show it. :func:`check_growth_bound` evaluates the hand
L(u) and the interval-arithmetic one (``Plant.derived_growth_bound_matrix``)
on a few (input, box) cases and logs a warning for every case where a hand
entry is smaller than the derived one. The derived bound is sound but may be
loose, so a smaller hand entry is *possibly* unsound, not proven wrong; the
warning says so.

Cases: up to ``count`` inputs (evenly spaced rows of the given inputs, or the
centre and corners of the input box) times the state box itself, its central
half and its two halves along its widest bounded dimension.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from systems.box import Box
from systems.errors import GrowthBoundError
from systems.validation import positive_integer

_log = logging.getLogger(__name__)

SMALLER_TOLERANCE = 1e-9
"""A hand entry counts as smaller when below derived - 1e-9 (1 + |derived|) (rounding)."""


@dataclass(frozen=True)
class GrowthBoundCheck:
    """The hand-written and the derived L(u) side by side.

    Attributes
    ----------
    checked : bool
        False when there was nothing to compare (no hand bound) or the derived
        bound could not be computed; ``reason`` says which.
    reason : str
    inputs : ndarray (K, m)
    boxes : tuple of Box
    hand, derived : ndarray (K, B, n, n)
    smaller : ndarray (K, B, n, n) of bool
        Where the hand entry is below the derived one (possibly unsound).
    """

    checked: bool
    reason: str = ""
    inputs: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    boxes: tuple = ()
    hand: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 0, 0)))
    derived: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 0, 0)))
    smaller: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 0, 0), dtype=bool))

    @property
    def consistent(self) -> bool:
        """Checked, and no hand entry below the derived one."""
        return self.checked and not bool(np.any(self.smaller))

    @property
    def largest_ratio(self) -> float:
        """max derived / hand over the entries where hand > 0 (> 1: hand smaller somewhere)."""
        positive = self.hand > 0
        if not self.checked or not np.any(positive):
            return float("nan")
        return float(np.max(self.derived[positive] / self.hand[positive]))


def check_growth_bound(plant, state_box: Box, inputs=None, count: int = 3) -> GrowthBoundCheck:
    """Compare ``plant``'s hand-written L(u) with the derived one (see module docstring)."""
    count = positive_integer(count, "check_growth_bound count")
    if not plant.has_growth_bound:
        return GrowthBoundCheck(False, f"{plant.name} has no hand-written growth bound: the "
                                "derived one is used")
    chosen = _inputs(plant, inputs, count)
    boxes = _boxes(state_box)
    hand = np.array([[plant.growth_bound_matrix(u, box) for box in boxes] for u in chosen])
    try:
        derived = np.array([[plant.derived_growth_bound_matrix(u, box) for box in boxes]
                            for u in chosen])
    except GrowthBoundError as error:
        _log.info("%s: the hand-written growth bound could not be checked: %s", plant.name,
                  error)
        return GrowthBoundCheck(False, f"the derived bound failed: {error}", chosen, boxes)
    smaller = hand < derived - SMALLER_TOLERANCE * (1.0 + np.abs(derived))
    result = GrowthBoundCheck(True, "", chosen, boxes, hand, derived, smaller)
    if np.any(smaller):
        k, b, i, j = (int(v) for v in np.argwhere(smaller)[0])
        _log.warning(
            "%s: the hand-written growth bound L(u) is smaller than the derived interval bound "
            "in %d of %d entries checked, e.g. L[%d, %d] = %.6g < %.6g for u = %s over %s: it "
            "may be unsound (eq. 4.1.16 needs L_ii >= D_i f_i and L_ij >= |D_j f_i| on the "
            "box); check it, or leave growth_bound out to use the derived one", plant.name,
            int(np.count_nonzero(smaller)), smaller.size, i, j, hand[k, b, i, j],
            derived[k, b, i, j], chosen[k].tolist(), boxes[b])
    return result


def _inputs(plant, inputs, count: int) -> np.ndarray:
    if inputs is None:
        box = plant.input_box
        if box.is_bounded:
            inputs = np.stack([box.center, box.lower, box.upper])
        else:
            inputs = np.clip(np.zeros(plant.m), box.lower, box.upper)[None, :]
    inputs = np.asarray(inputs, dtype=float).reshape(-1, plant.m)
    rows = np.unique(np.linspace(0, inputs.shape[0] - 1, min(count, inputs.shape[0]))
                     .round().astype(int))
    return inputs[rows]


def _boxes(box: Box) -> tuple[Box, ...]:
    width = np.where(np.isfinite(box.width), box.width, 0.0)
    center = np.where(np.isfinite(box.width), box.center, 0.0)
    bounded = np.isfinite(box.width)
    boxes = [box]
    if np.any(bounded & (width > 0)):
        half = Box(np.where(bounded, center - width / 4, box.lower),
                   np.where(bounded, center + width / 4, box.upper))
        k = int(np.argmax(np.where(bounded, width, -1.0)))
        lower_half_upper = box.upper.copy()
        lower_half_upper[k] = center[k]
        upper_half_lower = box.lower.copy()
        upper_half_lower[k] = center[k]
        boxes += [half, Box(box.lower, lower_half_upper), Box(upper_half_lower, box.upper)]
    return tuple(boxes)
