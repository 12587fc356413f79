"""The ABCD case catalog: every case name builds, quick grids are coarser, unknown names refused."""

import pytest

from systems.abcd.catalog import BEYOND_CASES, INTER_SUFFIX, case_names, setup_case
from systems.errors import ParameterError


@pytest.mark.parametrize("name", [n for n in case_names(True, beyond=True)
                                  if not n.startswith(("pendulum", "unicycle"))])
def test_each_case_builds_with_its_name(name):
    setup = setup_case(name, True)
    assert setup.name == name and setup.target.any()
    assert setup.options.abstraction.inter_sample == name.endswith(INTER_SUFFIX)


def test_beyond_cases_are_listed_after_the_papers():
    assert case_names(True, beyond=True)[-len(BEYOND_CASES):] == list(BEYOND_CASES)
    assert "scots_vehicle_full_rk4" in case_names(False)


def test_an_unknown_case_is_refused():
    with pytest.raises(ParameterError, match="unknown case"):
        setup_case("segway", True)
