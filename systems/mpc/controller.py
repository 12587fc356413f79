"""The MPC tracker as a Drake LeafSystem: a QP at every sample, its first input held.

Every dt (a discrete update at initialization, then periodic at t = dt, 2 dt, ..., like
:class:`~systems.abcd.lookup_controller.LookupController`) the system samples
the plant state x, solves the QP of :mod:`systems.mpc.qp` at the grid index of t
with δx_0 = x - x̄_k, and holds u = clip(ū_k + δu_0, u_min, u_max) until the next
sample. The clip is the last step whatever the solver returns, so every applied
input lies in the box by construction (the solver's own bounds hold only to its
tolerance; how far its input was outside is logged in ``clipped``).

A failed solve (the solver reports no success, e.g. its iteration limit, or a
non-finite solution) is never silent: it is counted in the discrete state
(``failures``, ``failed``) and the step falls back to the two-stage law
u_ref(t) - K(t) (x - x_ref(t)) - k0(t), saturated (``MpcDesign.fallback``).

Ports: input "x" (n); outputs "u" (m), the held input, and "solve_log"
(:data:`LOG_FIELDS`): the counters and the last sample's slack, solve time and
iterations, for a logger or a Monte-Carlo judge.

The QP program is scratch space owned by the system (built once, rewritten each
sample); the warm start lives in the discrete state. One system serves one
simulation at a time.
"""

from __future__ import annotations

import logging

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from systems.mpc.design import MpcDesign
from systems.mpc.qp import RAW_INPUT_TOLERANCE, TrackingQp
from systems.plants.plant import Plant
from systems.validation import instance_of

_log = logging.getLogger(__name__)

LOG_FIELDS = ("steps", "failures", "failed", "box_slack", "path_slack", "solve_s",
              "solve_cpu_s", "iterations", "clipped")
"""The entries of the "solve_log" output, in order: samples solved, failed solves so far,
1 if the last one failed, its max state-box slack (half-widths) and path slack (units of
h), its wall time and this process's CPU time in s, solver iterations, and how far the
solver's input lay outside the box before the clip."""


class MpcController(LeafSystem):
    """Sample-and-hold MPC tracker; input port "x", outputs "u" and "solve_log"."""

    def __init__(self, design: MpcDesign, plant: Plant | None = None,
                 allow_identity_mismatch: bool = False):
        super().__init__()
        instance_of(design, "MpcController design", MpcDesign)
        if plant is not None:
            design.tracker.check_plant(plant, allow_identity_mismatch)
        self._design = design
        self._qp = TrackingQp(design)
        n, m = design.num_states, design.num_inputs
        self._m = m
        self.DeclareVectorInputPort("x", n)
        u0 = np.clip(design.u_ref[0], design.input_lower, design.input_upper)
        self._log_state = self.DeclareDiscreteState(np.concatenate([u0, np.zeros(len(
            LOG_FIELDS))]))
        self._warm_state = self.DeclareDiscreteState(np.full(self._qp.num_variables, np.nan))
        # The first sample at initialization (before anything is logged), then every dt; a
        # periodic event of offset 0 would solve the t = 0 sample a second time.
        self.DeclareInitializationDiscreteUpdateEvent(self._sample)
        self.DeclarePeriodicDiscreteUpdateEvent(design.sample_period, design.sample_period,
                                                self._sample)
        ticket = {self.xd_ticket()}
        self.DeclareVectorOutputPort("u", m, self._output_u, prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("solve_log", len(LOG_FIELDS), self._output_log,
                                     prerequisites_of_calc=ticket)

    @property
    def design(self) -> MpcDesign:
        return self._design

    def _sample(self, context, discrete_state):
        t = context.get_time()
        x = self.get_input_port(0).Eval(context)
        design = self._design
        k = design.index(t)
        previous = context.get_discrete_state(self._log_state).get_value()
        warm = context.get_discrete_state(self._warm_state).get_value()
        step = self._qp.solve(k, x - design.x_ref[k], warm)
        log = dict(zip(LOG_FIELDS, previous[self._m:], strict=True))
        log["steps"] += 1
        if step.success:
            u = np.clip(step.input, design.input_lower, design.input_upper)
            clipped = float(np.max(np.abs(step.input - u)))
            if clipped > RAW_INPUT_TOLERANCE:
                _log.debug("MPC at t = %.4g: the solver's input lay %.3g outside the box",
                           t, clipped)
            log.update(failed=0.0, box_slack=step.box_slack, path_slack=step.path_slack,
                       clipped=clipped)
            warm_next = self._qp.shifted(step.solution)
        else:
            u = design.fallback(t, x)
            log["failures"] += 1
            log.update(failed=1.0, box_slack=np.nan, path_slack=np.nan, clipped=0.0)
            warm_next = np.full(self._qp.num_variables, np.nan)
            _log.info("MPC at t = %.4g: %s (%s); the two-stage law is applied (failure %d)",
                      t, "solve failed", step.status, int(log["failures"]))
        log.update(solve_s=step.solve_s, solve_cpu_s=step.solve_cpu_s,
                   iterations=float(step.iterations))
        values = np.concatenate([u, [log[name] for name in LOG_FIELDS]])
        discrete_state.get_mutable_vector(self._log_state).SetFromVector(values)
        discrete_state.get_mutable_vector(self._warm_state).SetFromVector(warm_next)

    def _output_u(self, context, output: BasicVector):
        output.SetFromVector(context.get_discrete_state(self._log_state).get_value()[:self._m])

    def _output_log(self, context, output: BasicVector):
        output.SetFromVector(context.get_discrete_state(self._log_state).get_value()[self._m:])
