"""Study lanes: the main job runs its studies two at a time, one in its own process and one in
a child process, where the machine has the cores for it.

Every study is independent (its own directory, seed streams and checks), and none keeps
both cores busy all the time: a design runs in a subprocess while the study waits, a
worst-case search is serial, figures are drawn on one core. Two lanes fill those gaps;
the studies are handed out longest first (``HAND_OUT_ORDER``) so that the lanes end
together. The benchmarks never share the machine: ``python -m studies`` runs them after
every study, one at a time (studies/__main__.py). The seconds a study reports for itself
(its total, a batch's wall time, a design's time) are then under the other lane's load;
the report says how many lanes ran.

The lane's child is forked from the fork server (systems/process_pools.py) as a study's
child is (studies/harness/child_process.py): its own session, Ctrl-C ignored (the main job
stops it), dead with the main process even when that one is SIGKILLed. It runs one study
per request, with this process's module path, and sends back the StudyResult; an error
that means the results cannot be written comes back and is raised in the main process, as if
the study had run there.
"""

from __future__ import annotations

import dataclasses
import importlib
import logging
import os
import signal
import sys
import threading
from collections.abc import Callable, Sequence

from studies.harness.cli import run_study
from studies.harness.config import StudyConfig
from studies.harness.environment import configure_logging
from studies.harness.files import ResultsWriteError
from studies.harness.results import StudyResult
from systems.parent_death import arm_parent_death_signal, release_fork_server
from systems.process_pools import worker_context

MAX_LANES = 2
"""More lanes than this would put three studies' Monte-Carlo pools on a 2-core machine."""
HAND_OUT_ORDER = ("compare", "chapter3", "chapter4", "beyond", "chapter2")
"""The studies from the longest to the shortest in the main job's runs; others after them."""

_log = logging.getLogger("studies")


class LaneStopped(Exception):
    """The lane's child was stopped (an interrupt) while it ran a study: that study did not
    finish."""


def default_lanes(executor_kind: str | None) -> int:
    """Two lanes on a machine with two or more cores and the local executor; one otherwise (a
    Dask cluster is shared by every study of the run through one client in this process)."""
    if executor_kind not in (None, "local"):
        return 1
    return max(1, min(MAX_LANES, os.cpu_count() or 1))


def hand_out_order(names: Sequence[str]) -> list[str]:
    """``names`` longest first: those of ``HAND_OUT_ORDER`` in its order, then the others."""
    known = [n for n in HAND_OUT_ORDER if n in names]
    return known + [n for n in names if n not in known]


def run_one(name: str, module_name: str, config: StudyConfig) -> StudyResult:
    """One study of the main job, timed and its summary written (benchmarks in quick mode)."""
    module = importlib.import_module(module_name)
    study_config = dataclasses.replace(config, quick=True) if name.startswith("bench_") \
        else config
    _log.info("running %s", name)
    result = run_study(name, module.run, study_config, getattr(module, "TITLE", name))
    _log.info("%s %s in %.1f s", name, "passed" if result.passed else "FAILED",
              result.elapsed_s)
    return result


class StudyLane:
    """A child process that runs studies sent to it, one at a time (module docstring)."""

    def __init__(self):
        context = worker_context("forkserver")
        self._connection, child_end = context.Pipe()
        self._process = context.Process(target=_lane_main, args=(child_end,),
                                        name="study lane")
        self._process.start()
        child_end.close()
        self._stopped = False

    def run(self, name: str, module_name: str, config: StudyConfig) -> StudyResult:
        """The study's result; LaneStopped if :meth:`stop` ended it; a failed result if the
        child died (a crash takes its study, not the run)."""
        config = dataclasses.replace(config, progress=None)  # the bars are the main process's
        try:
            self._connection.send((name, module_name, config, list(sys.path)))
            kind, payload = self._connection.recv()
        except (EOFError, OSError):
            if self._stopped:
                raise LaneStopped(name) from None
            self._process.join()
            return _died(name, self._process.exitcode)
        if kind == "write_error":
            raise ResultsWriteError(*payload)
        return payload

    def close(self) -> None:
        """Let the child end after its last study; stop it if it does not."""
        try:
            self._connection.send(None)
        except OSError:
            pass
        self._process.join(timeout=10.0)
        if self._process.is_alive():
            self.stop()

    def stop(self) -> None:
        """SIGKILL the child's process group (it and anything it started) and the child itself
        (which may not have made its own session yet), then reap it."""
        self._stopped = True
        for kill in (os.killpg, os.kill):
            try:
                kill(self._process.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
        self._process.join()
        self._connection.close()


def _died(name: str, exit_code) -> StudyResult:
    result = StudyResult(name, name, summary=(
        f"Study {name} ran in the main job's second lane, whose process died before it "
        "finished; this section holds only the failed check that says so."))
    result.check("ran to the end without its process dying", False,
                 f"the lane process ended with exit code {exit_code}")
    return result


def _lane_main(connection) -> None:
    """In the child: its own session, dies with the main job, then study after study."""
    os.setsid()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    release_fork_server()
    arm_parent_death_signal()
    configure_logging()
    while (request := connection.recv()) is not None:
        name, module_name, config, path = request
        sys.path[:0] = [entry for entry in path if entry not in sys.path]  # modules as here
        try:
            reply = ("result", run_one(name, module_name, config))
        except ResultsWriteError as error:
            reply = ("write_error", (error.path, error.reason))
        connection.send(reply)


def run_in_lanes(studies: dict[str, str], config: StudyConfig, lane: StudyLane | None,
                 check: Callable[[], None], done: Callable[[StudyResult], None],
                 run_here: Callable[[str, str, StudyConfig], StudyResult] = run_one) -> None:
    """Every study of ``studies`` (name -> module), longest first, by ``run_here`` in this
    process and, with a ``lane``, in the lane's child at the same time; each result to
    ``done`` as it ends. ``check()`` runs before each study (the run directory is still the
    run's). An error of either lane (ResultsWriteError, KeyboardInterrupt) stops the other
    and is raised here."""
    order, lock = hand_out_order(list(studies)), threading.Lock()
    failures: list[BaseException] = []

    def take() -> str | None:
        with lock:
            return order.pop(0) if order and not failures else None

    def lane_loop() -> None:
        try:
            while (name := take()) is not None:
                check()
                done(lane.run(name, studies[name], config))
        except LaneStopped:
            pass
        except BaseException as error:  # raised in the main thread once the lane ends
            failures.append(error)

    thread = None
    if lane is not None:
        thread = threading.Thread(target=lane_loop, name="study lane", daemon=True)
        thread.start()
    try:
        while (name := take()) is not None:
            check()
            done(run_here(name, studies[name], config))
        while thread is not None and thread.is_alive():
            thread.join(timeout=0.5)  # wakes for a signal: Ctrl-C stops the lane
    except BaseException:
        if lane is not None:
            lane.stop()
            thread.join()
        raise
    if failures:
        raise failures[0]
