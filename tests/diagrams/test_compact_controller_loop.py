"""Drake closed loops with the determinized, compact controllers meet their specifications.

The damped rotor (``tests.abcd.rotor_case``, a plant the paper does not have) with its
reach-avoid and reach-and-stay controllers, determinized and decoded from their compact
tables (``CompactController.to_controller``: exactly what is stored and exported to C), run
from sampled winning cells under a bounded disturbance in the Monte-Carlo runner; the judge
checks the specification on the samples independently of the synthesis. The same for the
automaton-carrying controller of a sequence (A, then B), in the ProductLookupController.
"""

import numpy as np
import pytest

from diagrams.abcd_loop import AbcdClosedLoopFactory, AbcdJudge, CellRegion
from diagrams.abcd_spec_loop import ProductClosedLoopFactory, SpecificationJudge
from diagrams.disturbance import BoundedDisturbance
from diagrams.monte_carlo import MonteCarloOptions, MonteCarloSamples, run_monte_carlo
from systems.abcd import sequence
from systems.abcd.compact_controller import CompactController
from systems.abcd.compact_product_controller import CompactProductController
from tests.abcd.rotor_case import (
    DISTURBANCE,
    OBSTACLE_REGION,
    SEEK_A,
    SEEK_B,
    STAY_TARGET,
    TARGET,
    TAU,
    rotor_abstraction,
    rotor_controller,
    rotor_product_controller,
)

RUNS = 8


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


@pytest.mark.slow
def test_compact_product_controller_closed_loop_meets_the_sequence():
    """The rotor visits A then B past the obstacle, driven by the decoded compact tables in
    the ProductLookupController; the judge reads the regions' boxes on the trajectory."""
    plant, _, a, _, _ = rotor_abstraction(periodic=False)
    compact = CompactProductController.from_controller(rotor_product_controller("co_safe"), a)
    controller = compact.to_controller()
    specification = sequence([SEEK_A, SEEK_B], avoid=[OBSTACLE_REGION])
    centres = controller.grid.centers(controller.cells)
    _, status, value = compact.lookup(centres, compact.start(centres))
    rng = np.random.default_rng(22)
    pick = rng.choice(np.flatnonzero((status == 0) & (value > 0)), size=8, replace=False)
    x0 = centres[pick]
    samples = MonteCarloSamples(x0, np.zeros(len(x0)), (value[pick] + 2.0) * TAU,
                                rng.integers(0, 2**31 - 1, size=len(x0)))
    factory = ProductClosedLoopFactory(plant, controller,
                                       BoundedDisturbance(DISTURBANCE, TAU, "vertex"))
    judge = SpecificationJudge.for_controller(controller, specification)
    result = run_monte_carlo(factory, judge, samples,
                             MonteCarloOptions(workers=1, max_step_size=TAU / 8))
    assert np.all(result.metric("sampled_guarantee_met") == 1.0)
    assert np.all(result.metric("first_acceptance") <= value[pick])
