r"""The automaton-carrying controller as a Drake LeafSystem: q is discrete state.

Every tau (a periodic discrete update at t = 0, tau, 2 tau, ...; the first sample
also at initialization) the system samples the plant state x_k, advances the
automaton state it keeps, q_k = delta(q_{k-1}, L(x2_k)) (q_0 = delta(q_init,
L(x2_0))), looks (q_k, x2_k) up in the ``ProductController`` and holds that input
until the next sample. A sample is read once: the discrete state records its
time, so the initialization event and the periodic event at t = 0 do not advance
the automaton twice.

Discrete state: [u (m), q, status, value, time of the last sample]. Outputs: "u"
(m), "automaton_state" (1), "status" (1: 0 active, 1 task done, -1 outside the
winning product states), "value" (1).

Outside the winning product states the guarantee is void: ``on_outside="raise"``
stops with OutsideDomainError, ``"hold"`` keeps the last input, sets q = -1 and
raises the status flag (the automaton is lost for the rest of the run).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from systems.abcd.controller import STATUS_OUTSIDE
from systems.abcd.lookup_controller import LookupControllerOptions
from systems.abcd.product_controller import ProductController
from systems.errors import OutsideDomainError, ParameterError
from systems.validation import instance_of

NEVER_SAMPLED = -np.inf
"""The last-sample time before the first sample."""


class ProductLookupController(LeafSystem):
    """Sample-and-hold lookup of a ``ProductController``; port "x"; outputs "u",
    "automaton_state", "status", "value"."""

    def __init__(self, controller: ProductController,
                 options: LookupControllerOptions | None = None, plant=None,
                 allow_identity_mismatch: bool = False):
        super().__init__()
        instance_of(controller, "ProductLookupController: controller", ProductController)
        options = LookupControllerOptions() if options is None else instance_of(
            options, "ProductLookupController: options", LookupControllerOptions)
        if plant is not None:
            controller.check_plant(plant, allow_identity_mismatch)
        self._controller = controller
        self._options = options
        n, m = controller.grid.dim, controller.inputs.shape[1]
        u0 = np.zeros(m) if options.initial_input is None else options.initial_input
        if u0.shape != (m,):
            raise ParameterError(f"ProductLookupController: initial_input must have shape "
                                 f"({m},), got {u0.shape}")
        self._m = m
        self.DeclareVectorInputPort("x", n)
        initial = np.concatenate([u0, [controller.initial_state, STATUS_OUTSIDE, -1.0,
                                       NEVER_SAMPLED]])
        self._state = self.DeclareDiscreteState(initial)
        self.DeclarePeriodicDiscreteUpdateEvent(controller.tau, 0.0, self._sample)
        self.DeclareInitializationDiscreteUpdateEvent(self._sample)
        ticket = {self.xd_ticket()}
        for name, first, size in (("u", 0, m), ("automaton_state", m, 1), ("status", m + 1, 1),
                                  ("value", m + 2, 1)):
            self.DeclareVectorOutputPort(name, size, self._output(first, size),
                                         prerequisites_of_calc=ticket)

    @property
    def controller(self) -> ProductController:
        return self._controller

    def _output(self, first: int, size: int):
        def calc(context, output: BasicVector):
            output.SetFromVector(
                context.get_discrete_state(self._state).get_value()[first:first + size])
        return calc

    def _sample(self, context, discrete_state):
        m = self._m
        previous = context.get_discrete_state(self._state).get_value()
        out = previous.copy()
        t = context.get_time()
        if previous[m + 3] == t:
            discrete_state.get_mutable_vector(self._state).SetFromVector(out)
            return
        x = self.get_input_port(0).Eval(context)
        q_before = int(previous[m])
        if previous[m + 3] == NEVER_SAMPLED:
            q = self._controller.start(x[None, :])
        else:
            q = self._controller.advance(q_before, x[None, :])
        u, status, value = self._controller.lookup(x[None, :], q)
        out[m + 3] = t
        if status[0] == STATUS_OUTSIDE:
            if self._options.on_outside == "raise":
                raise OutsideDomainError(
                    f"ProductLookupController: (q, x) = ({int(q[0])}, {x.tolist()}) at t = "
                    f"{t:.4g} is outside the winning product states; the guarantee is void "
                    "(use on_outside='hold' to continue with the last input)")
            out[m:m + 3] = [-1.0, STATUS_OUTSIDE, -1.0]
        else:
            out[:m] = u[0]
            out[m:m + 3] = [q[0], status[0], value[0]]
        discrete_state.get_mutable_vector(self._state).SetFromVector(out)
