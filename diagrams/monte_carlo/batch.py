"""One Monte-Carlo batch as every backend receives it, and the check that it can be sent."""

from __future__ import annotations

import pickle
from dataclasses import dataclass

from diagrams.monte_carlo.inputs import MonteCarloOptions, MonteCarloSamples
from diagrams.monte_carlo.records import Judge
from diagrams.monte_carlo.session import ClosedLoopFactory, SimulationSession, describe
from systems.errors import ParameterError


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
