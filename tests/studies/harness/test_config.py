"""A study's configuration: seeded streams."""

import numpy as np

from studies.harness.config import StudyConfig


def test_seeded_streams_are_reproducible_and_independent():
    config = StudyConfig(seed=5)
    assert np.array_equal(config.rng(1).random(3), StudyConfig(seed=5).rng(1).random(3))
    assert not np.array_equal(config.rng(1).random(3), config.rng(2).random(3))
