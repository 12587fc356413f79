"""The reference gate: "solved" passes, "acceptable" warns, "failed" is refused with the why
and the what-to-try, unless allowed (systems/trajopt/reference_gate.py)."""

import logging
import warnings

import pytest

from systems.errors import FailedReferenceError, ParameterTypeError, ReferenceQualityWarning
from systems.trajopt import ALLOW_FLAG, check_reference_quality, solve_trajectory
from systems.trajopt.catalog import pendulum_swing_up
from tests.failed_references import acceptable_swing_up, failed_swing_up


def test_a_failed_solve_is_refused_saying_why_and_what_to_try():
    reference = failed_swing_up()
    with pytest.raises(FailedReferenceError) as caught:
        check_reference_quality(reference, "some_design")
    message = str(caught.value)
    assert message.startswith("some_design: ")
    assert f"{reference.replay_final_error:.3g}" in message
    assert f"{reference.replay_tolerance:.3g}" in message
    for remedy in ("refine_mesh", "MultipleShootingOptions", "multistart", ALLOW_FLAG):
        assert remedy in message
    assert caught.value.quality_detail


def test_a_failed_solve_allowed_explicitly_warns(caplog):
    with caplog.at_level(logging.WARNING), pytest.warns(ReferenceQualityWarning,
                                                        match="allow_failed_reference=True"):
        check_reference_quality(failed_swing_up(), "some_design", allow_failed_reference=True)
    assert "some_design" in caplog.text


def test_an_acceptable_solve_warns_and_a_solved_one_is_silent(caplog):
    with caplog.at_level(logging.WARNING), pytest.warns(ReferenceQualityWarning,
                                                        match="'acceptable'"):
        check_reference_quality(acceptable_swing_up(), "some_design")
    assert "some_design" in caplog.text
    solved = solve_trajectory(pendulum_swing_up())
    assert solved.quality == "solved"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_reference_quality(solved, "some_design")


def test_the_flag_must_be_a_bool():
    with pytest.raises(ParameterTypeError, match=ALLOW_FLAG):
        check_reference_quality(failed_swing_up(), "some_design", allow_failed_reference="yes")
