"""The scalar closed loops and fault-injecting judges that the worker-pool and Dask tests share.

The closed loop is x' = -x + u with u = -x, or a controller that turns NaN for
x > NAN_ABOVE (Drake's error-controlled step then loops for ever inside C++,
ignoring SIGINT). The judges delegate to a TrackingJudge, but raise or SIGKILL
their own worker on one sample. Everything here is picklable by reference, so
process-pool and Dask workers can rebuild it.
"""

from __future__ import annotations

import dataclasses
import os
import signal
import time
from pathlib import Path

import numpy as np
from pydrake.systems.framework import LeafSystem
from pydrake.systems.primitives import MatrixGain

from diagrams.closed_loop import assemble_closed_loop
from diagrams.monte_carlo import MonteCarloOptions, MonteCarloSamples
from diagrams.tracking_judge import TrackingJudge
from systems.box import Box
from systems.plants import Plant

NAN_ABOVE = 4.0
END_TIME = 5.0
TOLERANCE = 1e-2  # |x(5)| = |x0| e^-10 for the stable loop


def decay_field(x, u):
    return [-x[0] + u[0]]


def decay() -> Plant:
    return Plant("decay", decay_field, ("x",), ("u",), Box([-np.inf], [np.inf]))


@dataclasses.dataclass(frozen=True)
class StableLoop:
    """x' = -x + u with u = -x."""

    def build(self):
        return assemble_closed_loop(decay(), MatrixGain(np.array([[-1.0]])))


class NanAbove(LeafSystem):
    """u = -x, but NaN once x > NAN_ABOVE."""

    def __init__(self):
        super().__init__()
        self.DeclareVectorInputPort("x", 1)
        self.DeclareVectorOutputPort("u", 1, self._calc)

    def _calc(self, context, output):
        x = self.get_input_port(0).Eval(context)[0]
        output.SetAtIndex(0, np.nan if x > NAN_ABOVE else -x)


@dataclasses.dataclass(frozen=True)
class FaultyJudge:
    """The judge ``inner``, with a fault on sample ``victim``: each subclass defines
    ``fault(record)``."""

    inner: TrackingJudge
    victim: int

    @property
    def metric_names(self):
        return self.inner.metric_names

    def __call__(self, record):
        if record.index == self.victim:
            self.fault(record)
        return self.inner(record)


@dataclasses.dataclass(frozen=True)
class KillingJudge(FaultyJudge):
    """SIGKILLs its own worker on sample ``victim``, at most ``times`` times over all
    processes (counted by marker files in ``markers``)."""

    markers: str
    times: int

    def fault(self, record):
        done = sorted(Path(self.markers).glob("kill-*"))
        if len(done) < self.times:
            (Path(self.markers) / f"kill-{len(done)}-{os.getpid()}").touch()
            os.kill(os.getpid(), signal.SIGKILL)


@dataclasses.dataclass(frozen=True)
class RaisingJudge(FaultyJudge):
    """Raises ZeroDivisionError on sample ``victim``."""

    def fault(self, record):
        raise ZeroDivisionError("the judge divided by zero")


def tracking_judge() -> TrackingJudge:
    return TrackingJudge(goal_state=np.zeros(1), tolerance=TOLERANCE)


def samples(count: int, bad: tuple[int, ...] = ()) -> MonteCarloSamples:
    """x0 spread over [-2, 2]; the ``bad`` ones start beyond NAN_ABOVE."""
    x0 = np.linspace(-2.0, 2.0, count)[:, None]
    for index in bad:
        x0[index] = 2.0 * NAN_ABOVE
    return MonteCarloSamples(x0, np.zeros(count), np.full(count, END_TIME),
                             np.arange(count) + 100)


def alive(pid: int) -> bool:
    """Process ``pid`` exists and is not a zombie (Linux /proc)."""
    try:
        state = Path(f"/proc/{pid}/status").read_text().split("State:\t", 1)[1]
    except (OSError, IndexError):
        return False
    return not state.startswith("Z")


HELPERS = ("multiprocessing.forkserver", "multiprocessing.resource_tracker")
"""What the command line of multiprocessing's own helper processes names (they are no workers)."""


def workers_of(parent: int) -> set[int]:
    """Live (not zombie) worker processes of ``parent`` (Linux /proc): its children, and the
    children of its fork server, but not the fork server and resource tracker themselves."""
    workers = set()
    for pid in _children_of(parent):
        try:
            command = Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace")
        except OSError:
            continue
        if "multiprocessing.forkserver" in command:
            workers |= _children_of(pid)
        elif not any(helper in command for helper in HELPERS):
            workers.add(pid)
    return workers


def _children_of(parent: int) -> set[int]:
    children = set()
    for status in Path("/proc").glob("[0-9]*/status"):
        try:
            text = status.read_text()
        except OSError:
            continue
        fields = dict(line.split(":\t", 1) for line in text.splitlines() if ":\t" in line)
        if int(fields.get("PPid", "0")) == parent and not fields["State"].startswith("Z"):
            children.add(int(status.parent.name))
    return children


def options(**changes) -> MonteCarloOptions:
    return dataclasses.replace(MonteCarloOptions(workers=2, chunk_size=3), **changes)


@dataclasses.dataclass(frozen=True)
class HangingJudge(FaultyJudge):
    """Sleeps ``seconds`` on sample ``victim`` before judging it (a judge that hangs)."""

    seconds: float

    def fault(self, record):
        time.sleep(self.seconds)


@dataclasses.dataclass(frozen=True)
class InterruptingJudge(FaultyJudge):
    """Raises KeyboardInterrupt from its own code on sample ``victim`` (no signal involved)."""

    def fault(self, record):
        raise KeyboardInterrupt("the judge raised KeyboardInterrupt itself")


@dataclasses.dataclass(frozen=True)
class CtrlCJudge(FaultyJudge):
    """Sends SIGINT to its own process on sample ``victim`` (a user's Ctrl-C during judging,
    in the process that runs the judge)."""

    def fault(self, record):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(1.0)  # the handler raises KeyboardInterrupt here
