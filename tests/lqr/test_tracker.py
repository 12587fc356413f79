"""The two-stage tracker: design, its Drake System against the Python law, persistence, errors."""

import dataclasses

import numpy as np
import pytest

from systems.errors import (
    IdentityMismatchError,
    NotAnEquilibriumError,
    ParameterError,
    ParameterTypeError,
)
from systems.lqr.stage2 import design_stage2
from systems.lqr.tracker import TwoStageTracker, TwoStageTrackerOptions, design_two_stage_tracker
from systems.plants import Pendulum, PendulumParameters

PAPER_Q_PENDULUM = np.diag([10.0, 1.0])  # eq. (3.4.1)
PAPER_R = np.array([[20.0]])  # eq. (3.4.1), (3.4.3)
LAW_AGREEMENT = 1e-10  # Drake System output vs the law evaluated in numpy
GAIN_CONTINUITY = 1e-9  # K(t_f) vs K_stage1 when the reference ends at (x_f, u_f)


@pytest.fixture(scope="module")
def tracker(pendulum, swing_up):
    options = TwoStageTrackerOptions(Q=PAPER_Q_PENDULUM, R=PAPER_R)
    return design_two_stage_tracker(pendulum, swing_up, options)


def _system_output(system, t, x):
    context = system.CreateDefaultContext()
    context.SetTime(t)
    system.get_input_port(0).FixValue(context, x)
    u = system.GetOutputPort("u").Eval(context)
    error = system.GetOutputPort("tracking_error").Eval(context)
    return u, error


def test_design_links_the_stages(tracker):
    np.testing.assert_array_equal(tracker.Qf, tracker.S_stage1)
    np.testing.assert_allclose(tracker.S.value(tracker.t_f), tracker.S_stage1, atol=1e-12)
    np.testing.assert_allclose(tracker.K.value(tracker.t_f), tracker.K_stage1,
                               atol=GAIN_CONTINUITY)
    assert tracker.terminal_gap < 1e-9


@pytest.mark.parametrize("saturate", [False, True])
def test_system_equals_the_law_before_and_long_after_t_f(tracker, saturate):
    design = tracker.with_saturation(saturate)
    system = design.controller_system()
    rng = np.random.default_rng(4)
    times = np.concatenate([np.linspace(design.t0, design.t_f, 7),
                            design.t_f + np.array([1e-3, 0.7, 3.0, 50.0])])
    for t in times:
        x = design.x_ref.value(min(t, design.t_f)).reshape(-1) + rng.uniform(-1.0, 1.0, 2)
        u, error = _system_output(system, t, x)
        np.testing.assert_allclose(u, design.control(t, x), atol=LAW_AGREEMENT)
        centre = design.x_ref.value(t).reshape(-1) if t < design.t_f else design.x_f
        np.testing.assert_allclose(error, x - centre, atol=LAW_AGREEMENT)
        if saturate:
            assert np.all(np.abs(u) <= 5.0)


def test_after_t_f_the_law_is_the_stage1_law(tracker):
    system = tracker.controller_system()
    x = tracker.x_f + np.array([0.2, -0.3])
    u, _ = _system_output(system, tracker.t_f + 10.0, x)
    np.testing.assert_allclose(u, tracker.u_f - tracker.K_stage1 @ (x - tracker.x_f),
                               atol=LAW_AGREEMENT)


def test_save_and_load_round_trip_exactly(tracker, tmp_path):
    path = tracker.save(tmp_path / "tracker.npz")
    loaded = TwoStageTracker.load(path)
    for t in np.linspace(tracker.t0, tracker.t_f, 17):
        for name in ("K", "S", "k0", "x_ref", "u_ref"):
            np.testing.assert_array_equal(getattr(loaded, name).value(t),
                                          getattr(tracker, name).value(t))
    for name in ("Q", "R", "Qf", "x_f", "u_f", "K_stage1", "S_stage1"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(tracker, name))
    assert (loaded.t0, loaded.t_f, loaded.saturate) == (tracker.t0, tracker.t_f,
                                                        tracker.saturate)


def test_the_design_records_its_plants_identity(tracker, pendulum):
    assert tracker.plant_identity == pendulum.identity()
    assert tracker.saturate  # the plant's box holds by default


def test_goal_input_that_is_not_an_equilibrium_raises(pendulum, swing_up):
    options = TwoStageTrackerOptions(Q=PAPER_Q_PENDULUM, R=PAPER_R, goal_input=[1.0])
    with pytest.raises(NotAnEquilibriumError, match="goal_input"):
        design_two_stage_tracker(pendulum, swing_up, options)


@pytest.mark.parametrize("changes, error, field", [
    ({"goal_state": [np.nan, 0.0]}, ParameterError, "goal_state"),
    ({"goal_input": [np.inf]}, ParameterError, "goal_input"),
    ({"Q": "10"}, ParameterTypeError, "Q"),
    ({"R": [["a"]]}, ParameterTypeError, "R"),
    ({"Q": np.diag([np.nan, 1.0])}, ParameterError, "Q"),
    ({"equilibrium_tolerance": np.nan}, ParameterError, "equilibrium_tolerance"),
    ({"equilibrium_tolerance": -1.0}, ParameterError, "equilibrium_tolerance"),
    ({"saturate": "yes"}, ParameterTypeError, "saturate"),
    ({"use_square_root_method": 1}, ParameterTypeError, "use_square_root_method"),
])
def test_bad_options_raise_typed_errors_naming_the_field(changes, error, field):
    values = {"Q": PAPER_Q_PENDULUM, "R": PAPER_R, **changes}
    with pytest.raises(error, match=f"TwoStageTrackerOptions.{field}"):
        TwoStageTrackerOptions(**values)


def test_bad_design_arguments_raise_typed_errors(pendulum, swing_up):
    options = TwoStageTrackerOptions(Q=PAPER_Q_PENDULUM, R=PAPER_R)
    with pytest.raises(ParameterTypeError, match="design_two_stage_tracker plant"):
        design_two_stage_tracker("pendulum", swing_up, options)
    with pytest.raises(ParameterTypeError, match="design_two_stage_tracker options"):
        design_two_stage_tracker(pendulum, swing_up, {"Q": PAPER_Q_PENDULUM})


def test_unknown_option_names_raise():
    with pytest.raises(ParameterError, match="unknown parameter.*'saturation'"):
        TwoStageTrackerOptions.from_mapping({"Q": np.eye(2), "R": 1.0, "saturation": True})
    with pytest.raises(TypeError):
        TwoStageTrackerOptions(Q=np.eye(2), R=1.0, Qf=np.eye(2))  # Qf is not an option


def _with_identity(reference, plant):
    return dataclasses.replace(reference, plant_identity=plant.identity())


def test_a_reference_of_other_dynamics_is_refused(pendulum, swing_up):
    """A 1 kg pendulum's swing-up given to a 2 kg pendulum's tracker: refused, naming the
    dynamics; allowed on purpose with a warning; other input bounds alone are no mismatch."""
    options = TwoStageTrackerOptions(Q=PAPER_Q_PENDULUM, R=PAPER_R)
    reference = _with_identity(swing_up, pendulum)
    heavy = Pendulum(PendulumParameters(mass=2.0))
    with pytest.raises(IdentityMismatchError, match="dynamics_sha256.*allow_identity_mismatch"):
        design_two_stage_tracker(heavy, reference, options)
    with pytest.raises(IdentityMismatchError, match="dynamics_sha256"):
        design_stage2(heavy, reference, options.Q, options.R, np.eye(2))
    tracker = design_two_stage_tracker(heavy, reference, options, allow_identity_mismatch=True)
    assert tracker.plant_identity == heavy.identity()
    stronger = Pendulum(input_limit=8.0)
    assert stronger.identity()["input_upper"] != pendulum.identity()["input_upper"]
    design_two_stage_tracker(stronger, reference, options)
    with pytest.raises(ParameterTypeError, match="allow_identity_mismatch"):
        design_two_stage_tracker(heavy, reference, options, allow_identity_mismatch="yes")
