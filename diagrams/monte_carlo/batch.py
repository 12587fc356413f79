"""One Monte-Carlo batch as every backend receives it, how it is pickled, and the check that it
can be sent.

:func:`dumps_for_workers` is the process pool's pickler: Drake's PiecewisePolynomial (the
tracker's K(t), S(t), k0(t), a reference's x(t), u(t), a filter's gains) travels as its breaks
and local-time coefficient arrays (systems/lqr/piecewise.py) and is rebuilt from them, the same
values bit for bit, instead of through pydrake's own pickling, which builds one Python
polynomial object per entry and segment and dominated the cost of sending a batch.
"""

from __future__ import annotations

import copyreg
import io
import pickle
from dataclasses import dataclass

from pydrake.trajectories import PiecewisePolynomial

from diagrams.monte_carlo.inputs import MonteCarloOptions, MonteCarloSamples
from diagrams.monte_carlo.records import Judge
from diagrams.monte_carlo.session import ClosedLoopFactory, SimulationSession, describe
from systems.errors import ParameterError
from systems.lqr.piecewise import from_arrays, to_arrays


@dataclass(frozen=True, eq=False)
class Batch:
    """Everything a worker needs, sent to it once (inherited under fork).

    ``samples`` are the whole batch's (a chunk is ``samples.take(start, stop)``);
    ``num_metrics`` is ``len(judge.metric_names)``, for error records.
    """

    factory: ClosedLoopFactory
    judge: Judge
    samples: MonteCarloSamples
    options: MonteCarloOptions
    num_metrics: int
    session: SimulationSession | None = None  # the parent's, inherited under fork only


def _reduce_piecewise(trajectory: PiecewisePolynomial):
    return from_arrays, to_arrays(trajectory)


_WORKER_DISPATCH = copyreg.dispatch_table.copy()
_WORKER_DISPATCH[PiecewisePolynomial] = _reduce_piecewise


def dumps_for_workers(thing) -> bytes:
    """``pickle.dumps(thing)``, with every PiecewisePolynomial sent as arrays (module docstring);
    ``pickle.loads`` reads it back."""
    buffer = io.BytesIO()
    pickler = pickle.Pickler(buffer, protocol=pickle.HIGHEST_PROTOCOL)
    pickler.dispatch_table = _WORKER_DISPATCH
    pickler.dump(thing)
    return buffer.getvalue()


def check_picklable(factory, judge, why: str, dumps=pickle.dumps,
                    fix: str = "use module-level classes and functions (or start_method "
                    "'fork', safe only while your process runs no other thread)") -> None:
    """ParameterError naming the factory or judge that ``dumps`` cannot pickle, ``why`` it must
    pickle (which backend), and the ``fix``."""
    for what, thing in (("factory", factory), ("judge", judge)):
        try:
            dumps(thing)
        except Exception as error:
            raise ParameterError(
                f"run_monte_carlo: the {what} {describe(thing)} cannot be pickled ({error}), "
                f"which {why} needs; {fix}") from None
