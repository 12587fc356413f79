"""The refined controller C1 = C2 o Q as a Drake LeafSystem (paper Theorem 4.1.1, Figure B.1).

Every tau (a periodic discrete update at t = 0, tau, 2 tau, ...) the system
samples the plant state x, quantizes it to its cell (Q), looks the cell up
in the synthesized ``Controller`` and holds that input until the next
sample: a zero-order hold, as the abstraction assumes.

Outputs: "u" (m), the held input; "status" (1): 0 in a winning cell, 1 in
the goal, -1 outside the winning domain; "value" (1): the cell's worst-case
steps to the goal (-1 outside).

Outside the winning domain the guarantee is void. ``on_outside="raise"``
stops the simulation with OutsideDomainError; ``"hold"`` (the stated
fallback) keeps the last input and raises the status flag, so a
Monte-Carlo run can record the failure and go on.

Given the ``plant`` it will drive, the system refuses a controller made for
another plant (``Controller.check_plant``) unless
``allow_identity_mismatch=True``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from systems.abcd.controller import STATUS_OUTSIDE, Controller
from systems.errors import OutsideDomainError, ParameterError
from systems.validation import finite_array, instance_of, one_of

ON_OUTSIDE = ("raise", "hold")


@dataclass(frozen=True)
class LookupControllerOptions:
    """Attributes
    ----------
    on_outside : str
        "raise" (OutsideDomainError) or "hold" (keep the last input, flag it).
    initial_input : ndarray (m,), optional
        Held before the first sample if that sample is outside (default zeros).
    """

    on_outside: str = "hold"
    initial_input: np.ndarray | None = None

    def __post_init__(self):
        one_of(self.on_outside, "LookupControllerOptions.on_outside", ON_OUTSIDE)
        if self.initial_input is not None:
            object.__setattr__(self, "initial_input", finite_array(
                self.initial_input, "LookupControllerOptions.initial_input").reshape(-1))


class LookupController(LeafSystem):
    """Sample-and-hold lookup of a synthesized controller; input port "x", outputs "u", "status"."""

    def __init__(self, controller: Controller, options: LookupControllerOptions | None = None,
                 plant=None, allow_identity_mismatch: bool = False):
        super().__init__()
        instance_of(controller, "LookupController: controller", Controller)
        options = LookupControllerOptions() if options is None else instance_of(
            options, "LookupController: options", LookupControllerOptions)
        if plant is not None:
            controller.check_plant(plant, allow_identity_mismatch)
        self._controller = controller
        self._options = options
        n, m = controller.grid.dim, controller.inputs.shape[1]
        u0 = np.zeros(m) if options.initial_input is None else options.initial_input
        if u0.shape != (m,):
            raise ParameterError(f"LookupController: initial_input must have shape ({m},), got "
                                 f"{u0.shape}")
        self._m = m
        self.DeclareVectorInputPort("x", n)
        # Discrete state: [u (m), status, value].
        self._state = self.DeclareDiscreteState(np.concatenate([u0, [STATUS_OUTSIDE, -1.0]]))
        self.DeclarePeriodicDiscreteUpdateEvent(controller.tau, 0.0, self._sample)
        self.DeclareInitializationDiscreteUpdateEvent(self._sample)
        ticket = {self.xd_ticket()}
        self.DeclareVectorOutputPort("u", m, self._output_u, prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("status", 1, self._output_status,
                                     prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("value", 1, self._output_value,
                                     prerequisites_of_calc=ticket)

    @property
    def controller(self) -> Controller:
        return self._controller

    def _sample(self, context, discrete_state):
        x = self.get_input_port(0).Eval(context)
        u, status, value = self._controller.lookup(x[None, :])
        previous = context.get_discrete_state(self._state).get_value()
        out = previous.copy()
        if status[0] == STATUS_OUTSIDE:
            if self._options.on_outside == "raise":
                raise OutsideDomainError(
                    f"LookupController: x = {x.tolist()} at t = {context.get_time():.4g} is "
                    "outside the winning domain; the guarantee is void (use on_outside='hold' "
                    "to continue with the last input)")
            out[self._m] = STATUS_OUTSIDE
            out[self._m + 1] = -1.0
        else:
            out[: self._m] = u[0]
            out[self._m] = status[0]
            out[self._m + 1] = value[0]
        discrete_state.get_mutable_vector(self._state).SetFromVector(out)

    def _output_u(self, context, output: BasicVector):
        output.SetFromVector(context.get_discrete_state(self._state).get_value()[: self._m])

    def _output_status(self, context, output: BasicVector):
        output.SetFromVector(context.get_discrete_state(self._state).get_value()[self._m:
                                                                                 self._m + 1])

    def _output_value(self, context, output: BasicVector):
        output.SetFromVector(context.get_discrete_state(self._state).get_value()[self._m + 1:])
