"""The raw-measurement baseline: x_raw = x_ref(t) + C^+ (y - C x_ref(t)), checked by formula."""

import numpy as np
import pytest
from pydrake.trajectories import PiecewisePolynomial

from systems.estimation.estimator import ESTIMATE_PORT, MEASUREMENT_PORT, raw_measurement_system

EXACT = 1e-12


@pytest.mark.parametrize("C", [np.array([[1.0, 0.0]]),  # the pendulum's angle
                               np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])],
                         ids=["angle", "two positions"])
def test_the_raw_estimate_takes_the_unmeasured_states_from_the_reference(C):
    n = C.shape[1]
    times = np.array([0.0, 1.0, 2.0])
    rng = np.random.default_rng(0)
    samples = rng.normal(size=(n, times.size))
    x_ref = PiecewisePolynomial.FirstOrderHold(times, samples)
    x_f = rng.normal(size=n)
    system = raw_measurement_system(x_ref, x_f, C, num_inputs=1)
    context = system.CreateDefaultContext()
    pinv = np.linalg.pinv(C)
    for t in (0.3, 1.7, 2.5):  # inside the reference, and after it (held at x_f)
        y = rng.normal(size=C.shape[0])
        context.SetTime(t)
        system.GetInputPort(MEASUREMENT_PORT).FixValue(context, y)
        system.get_input_port(1).FixValue(context, np.zeros(1))
        estimate = system.GetOutputPort(ESTIMATE_PORT).Eval(context)
        reference = x_ref.value(t).ravel() if t <= times[-1] else x_f
        expected = reference + pinv @ (y - C @ reference)
        np.testing.assert_allclose(estimate, expected, atol=EXACT)
