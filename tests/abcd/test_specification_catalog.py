"""The specification cases the study and the benchmark share: regions, automata, starts."""

import numpy as np
import pytest

from systems.abcd.specification_catalog import (
    SPECIFICATION_CASES,
    VEHICLE_WAYPOINT,
    setup_specification_case,
)
from systems.errors import ParameterError
from systems.plants.scots_vehicle import SCOTS_VEHICLE_TARGET


@pytest.mark.parametrize("name", SPECIFICATION_CASES)
def test_each_case_has_reachable_regions_clear_of_its_obstacles(name):
    case = setup_specification_case(name)
    grid = case.grid
    for region in case.specification.regions:
        cells = region.cell_mask(grid)
        assert cells.any() and not np.any(cells & case.avoid), region.name
    start = case.initial_state[None, :]
    assert not case.specification.in_avoid(start)[0]
    assert grid.point_to_flat(start)[0] >= 0 and not case.avoid[grid.point_to_flat(start)[0]]
    assert case.baseline_target.any() and not np.any(case.baseline_target & case.avoid)


def test_vehicle_orders_and_patrol_condition():
    forward = setup_specification_case("vehicle_sequence").specification
    backward = setup_specification_case("vehicle_sequence_reversed").specification
    assert forward.order == ("waypoint", "target") and backward.order == ("target", "waypoint")
    assert forward.regions[0].boxes == (VEHICLE_WAYPOINT,)
    assert forward.regions[1].boxes == (SCOTS_VEHICLE_TARGET,)
    patrol = setup_specification_case("unicycle_patrol")
    assert patrol.specification.condition == "buchi" and patrol.disturbance is not None
    assert patrol.grid.periodic == (False, False, True)
    with pytest.raises(ParameterError, match="unknown case"):
        setup_specification_case("vehicle_patrol")
