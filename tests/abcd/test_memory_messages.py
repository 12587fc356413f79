"""A memory refusal prints its sizes in units that show the numbers (format_bytes)."""

import numpy as np
import pytest

from systems.abcd import AbstractionOptions, GrowthBound, UniformGrid, compute_abstraction
from systems.abcd.memory import format_bytes, refuse_if_over
from systems.box import Box
from systems.errors import MemoryLimitError


@pytest.mark.parametrize("size, text", [
    (0, "0 bytes"), (1, "1 byte"), (999, "999 bytes"), (1000, "0.977 KiB"),
    (1536, "1.50 KiB"), (10 * 2**20, "10.0 MiB"), (123456789, "118 MiB"),
    (1023.99 * 2**20, "1.00 GiB"), (2**31, "2.00 GiB"), (3 * 2**40, "3.00 TiB")])
def test_sizes_get_three_figures_in_the_unit_of_their_size(size, text):
    assert format_bytes(size) == text


def test_a_refusal_of_a_small_limit_shows_both_numbers():
    with pytest.raises(MemoryLimitError) as info:
        refuse_if_over(1800, 1000, "the abstraction", "raise the limit")
    assert "needs about 1.76 KiB, more than the limit 0.977 KiB; raise the limit" \
        in str(info.value)
    assert "0 MiB" not in str(info.value)


def test_a_tiny_memory_limit_through_the_public_api_is_readable():
    grid = UniformGrid.from_box(Box([0.0], [1.0]), [0.01])
    growth = GrowthBound(matrix=lambda u, box: np.zeros((1, 1)))
    with pytest.raises(MemoryLimitError) as info:
        compute_abstraction(lambda X, U: U.copy(), grid, np.zeros((3, 1)), growth,
                            AbstractionOptions(tau=0.1, memory_limit_bytes=1000))
    message = str(info.value)
    assert "0 MiB" not in message and "the limit 0.977 KiB" in message, message
