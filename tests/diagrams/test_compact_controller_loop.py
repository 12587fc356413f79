"""A Drake closed loop with the determinized, compact controller reaches its goal.

The damped rotor (``tests.abcd.rotor_case``, a plant the paper does not have) with its
reach-avoid and reach-and-stay controllers, determinized and decoded from their compact
tables (``CompactController.to_controller``: exactly what is stored and exported to C), run
from sampled winning cells under a bounded disturbance in the Monte-Carlo runner; the judge
checks the specification on the samples independently of the synthesis.
"""

import numpy as np
import pytest

from diagrams.abcd_loop import AbcdClosedLoopFactory, AbcdJudge, CellRegion
from diagrams.disturbance import BoundedDisturbance
from diagrams.monte_carlo import MonteCarloOptions, MonteCarloSamples, run_monte_carlo
from systems.abcd.compact_controller import CompactController
from tests.abcd.rotor_case import (
    DISTURBANCE,
    STAY_TARGET,
    TARGET,
    TAU,
    rotor_abstraction,
    rotor_controller,
)

RUNS = 16


@pytest.mark.slow
@pytest.mark.parametrize("specification, goal_box", [("reach_avoid", TARGET),
                                                     ("reach_avoid_stay", STAY_TARGET)])
def test_compact_controller_closed_loop_succeeds(specification, goal_box):
    plant, grid, a, _, avoid = rotor_abstraction()
    compact = CompactController.from_controller(rotor_controller(specification), a)
    controller = compact.to_controller()
    rng = np.random.default_rng(21)
    far = np.flatnonzero(controller.value >= np.percentile(controller.value, 50))
    cells = controller.cells[rng.choice(far, size=RUNS, replace=False)]
    x0 = grid.centers(cells) + rng.uniform(-0.45, 0.45, size=(RUNS, 2)) * grid.eta
    values = compact.lookup(x0)[2]
    assert np.all(values > 0)
    extra = 8 if specification == "reach_avoid_stay" else 0
    samples = MonteCarloSamples(x0, np.zeros(RUNS), (values + 1.0 + extra) * TAU,
                                rng.integers(0, 2**31 - 1, size=RUNS))
    factory = AbcdClosedLoopFactory(plant, controller,
                                    BoundedDisturbance(DISTURBANCE, TAU, "vertex"))
    judge = AbcdJudge.for_controller(controller, CellRegion(grid, a.domain_mask()),
                                     CellRegion(grid, grid.cells_inside(goal_box)),
                                     CellRegion(grid, avoid))
    result = run_monte_carlo(factory, judge, samples,
                             MonteCarloOptions(workers=1, max_step_size=TAU / 8))
    assert np.all(result.metric("sampled_guarantee_met") == 1.0)
    assert np.all(result.metric("goal_sample") <= values)
