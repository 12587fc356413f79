r"""The specification itself checked on one sampled run of the true system.

Given the states x(k tau) of a run (and optionally every logged state between
samples), ``check_run`` reads which regions hold each sample *from the regions'
boxes* (``Specification.point_labels``), not from cells, and never from the
automaton state of a controller:

- a sequence or a recurrence (``Specification.order`` given) is matched greedily,
  without the automaton: the pointer i moves on at the first sample in region
  order[i] (one region per sample); each full pass is an acceptance (a completed
  sequence; a round of a recurrence, after which the pointer starts again);
- any other automaton is run on the box labels; an acceptance is a sample whose
  state is accepting.

Avoided regions are checked on every sample and every given state up to the first
acceptance (co-safe) or over the whole run (Büchi).

What a winning controller promises (``ProductController``), against which
``RunCheck.meets`` compares: the first acceptance within V(q_0, x_0) samples, and
for a recurrence each next one within ``round_bound`` = max V + 1 samples of the
previous (from an accepting product state the successor has value <= max V), so the
k-th within V(q_0, x_0) + (k - 1) round_bound. On the boxes the k-th acceptance comes
no later than on the cells (a cell "inside" a region lies in its box, and the greedy
match of a word whose labels hold more regions advances no later), so the check is the
k-th-acceptance bound, not the gap between two acceptances on the boxes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from systems.abcd.specification import Specification
from systems.errors import DimensionError
from systems.validation import instance_of


@dataclass(frozen=True)
class RunCheck:
    """What one run did, read from its states.

    Attributes
    ----------
    acceptances : ndarray of int
        Sample indices of the acceptances (completed sequence, rounds).
    samples_in_avoid, states_in_avoid : int
        Samples, and given states between samples, in an avoided region (within the
        horizon of the condition).
    samples : int
    visits : tuple of (str, int)
        The regions matched in order, with their sample indices (sequences and
        recurrence; empty for a general automaton).
    """

    condition: str
    acceptances: np.ndarray
    samples_in_avoid: int
    states_in_avoid: int
    samples: int
    visits: tuple = ()

    @property
    def first_acceptance(self) -> float:
        """Sample index of the first acceptance (NaN if none)."""
        return float(self.acceptances[0]) if self.acceptances.size else np.nan

    @property
    def rounds(self) -> int:
        return int(self.acceptances.size)

    @property
    def largest_gap(self) -> float:
        """Most samples between two acceptances (NaN with fewer than two)."""
        return float(np.max(np.diff(self.acceptances))) if self.acceptances.size > 1 else np.nan

    def meets(self, first_bound: float, round_bound: float | None = None,
              between_samples: bool = False) -> bool:
        """The promise: the first acceptance within ``first_bound`` samples, no avoided
        sample (nor state, with ``between_samples``); for Büchi the k-th acceptance within
        first_bound + (k - 1) round_bound samples, for every k that fits in the run."""
        clean = self.samples_in_avoid == 0 and (not between_samples or self.states_in_avoid == 0)
        if not clean or not self.acceptances.size or self.first_acceptance > first_bound:
            return False
        if self.condition != "buchi":
            return True
        due = first_bound + round_bound * np.arange(self.acceptances.size)
        promised = 1 + int((self.samples - 1 - first_bound) // round_bound)
        return bool(np.all(self.acceptances <= due) and self.acceptances.size >= promised)


def acceptances(specification: Specification, sample_states) -> np.ndarray:
    """Sample indices of the acceptances of a run (module docstring)."""
    return _match(specification, sample_states)[0]


def _match(specification: Specification, sample_states) -> tuple[np.ndarray, tuple]:
    """(acceptances, visits): the greedy match of ``order``, or the automaton's run."""
    labels = specification.point_labels(sample_states)
    if specification.order:
        column = {name: k for k, name in enumerate(specification.names)}
        order = [column[name] for name in specification.order]
        hits, visits, i = [], [], 0
        for k in range(labels.shape[0]):
            if labels[k, order[i]]:
                visits.append((specification.order[i], k))
                i += 1
                if i == len(order):
                    hits.append(k)
                    i = 0
                    if specification.condition == "co_safe":
                        break
        return np.array(hits, dtype=np.int64), tuple(visits)
    states = specification.automaton.run(labels, specification.names)
    hits = np.flatnonzero(specification.automaton.accepting_mask()[states])
    return (hits[:1] if specification.condition == "co_safe" else hits), ()


def check_run(specification: Specification, sample_states, states=None,
              state_samples=None) -> RunCheck:
    """Check one run: ``sample_states`` (K, n) at t = k tau; ``states`` (P, n) between
    them at (fractional) sample indices ``state_samples`` (P,)."""
    instance_of(specification, "check_run: specification", Specification)
    xs = np.atleast_2d(np.asarray(sample_states, dtype=float))
    hits, visits = _match(specification, xs)
    co_safe = specification.condition == "co_safe"
    end = hits[0] if co_safe and hits.size else xs.shape[0] - 1
    in_avoid = int(np.count_nonzero(specification.in_avoid(xs[:end + 1])))
    between = 0
    if states is not None:
        states = np.atleast_2d(np.asarray(states, dtype=float))
        phase = np.asarray(state_samples, dtype=float).reshape(-1)
        if phase.size != states.shape[0]:
            raise DimensionError(f"check_run: {states.shape[0]} states but {phase.size} "
                                 "sample indices")
        between = int(np.count_nonzero(specification.in_avoid(states[phase <= end + 1e-9])))
    return RunCheck(specification.condition, hits, in_avoid, between, xs.shape[0], visits)
