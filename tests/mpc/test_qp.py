"""The MPC's QP: with no constraint active it is the discrete LQR of its own discretization
(checked against a backward Riccati recursion written here), whose law tends to the two-stage
tracker's as dt -> 0; with constraints active OSQP and Clarabel agree on the same program."""

import dataclasses

import numpy as np
import pytest
from pydrake.solvers import ClarabelSolver, OsqpSolver, SolverOptions

from systems.box import Box
from systems.errors import ParameterError, ParameterTypeError
from systems.mpc import MpcOptions, TrackingQp, design_mpc
from systems.trajopt.problem import PathConstraint

QP_AGREEMENT = 1e-6  # N m: Clarabel and OSQP (polished) vs the Riccati recursion
SOLVER_AGREEMENT = 1e-4  # N m: OSQP vs Clarabel on a program with active constraints


def riccati_first_input(design, k, dx0):
    """δu_0 of the finite-horizon LQR with affine dynamics and terminal cost S(t_{k+H}):
    V_j(δx) = δx' P_j δx + 2 q_j' δx + const, backward from P_H = S, q_H = 0."""
    window = design.window(k)
    dt, tracker = design.sample_period, design.tracker
    Qd, Rd = tracker.Q * dt, tracker.R * dt
    P, q = design.S[window[-1]], np.zeros(design.num_states)
    for g in window[:-1][::-1]:
        A, B, c = design.Ad[g], design.Bd[g], design.c[g]
        G = Rd + B.T @ P @ B
        K = np.linalg.solve(G, B.T @ P @ A)
        feed = np.linalg.solve(G, B.T @ (P @ c + q))
        gain, offset = K, feed
        q = (A - B @ K).T @ (P @ c + q)
        P = Qd + A.T @ P @ A - A.T @ P @ B @ K
    return -gain @ dx0 - offset


@pytest.mark.parametrize("horizon", [1, 5, 20])
def test_unconstrained_qp_is_the_discrete_lqr(wide_pendulum, wide_tracker, horizon):
    design = design_mpc(wide_pendulum, wide_tracker, MpcOptions(0.02, horizon))
    qp = TrackingQp(design)
    osqp = TrackingQp(design_mpc(wide_pendulum, wide_tracker, MpcOptions(0.02, horizon,
                                                                        solver="osqp")))
    rng = np.random.default_rng(1)
    for k in (0, 30, 95, 106, 140):  # along the swing-up, across t_f (about 2.14 s), after
        dx0 = rng.uniform(-0.3, 0.3, 2)
        step = qp.solve(k, dx0)
        assert step.success and step.box_slack == 0.0 and step.path_slack == 0.0
        expected = design.u_ref[design.window(k)[0]] + riccati_first_input(design, k, dx0)
        np.testing.assert_allclose(step.input, expected, atol=QP_AGREEMENT)
        np.testing.assert_allclose(osqp.solve(k, dx0).input, expected, atol=QP_AGREEMENT)


def test_law_tends_to_the_two_stage_tracker_as_dt_shrinks(wide_pendulum, wide_tracker):
    """Same horizon length H dt = 0.2 s; the gap to u_ref - K(t) δx - k0 shrinks like dt."""
    rng = np.random.default_rng(2)
    times = np.array([0.2, 0.8, 1.4, 2.0, 2.6])
    states = [wide_tracker.x_ref.value(min(t, wide_tracker.t_f)).reshape(-1)
              + rng.uniform(-0.2, 0.2, 2) for t in times]
    gaps = []
    for dt in (0.02, 0.01, 0.005):
        design = design_mpc(wide_pendulum, wide_tracker, MpcOptions(dt, int(round(0.2 / dt))))
        qp = TrackingQp(design)
        gap = 0.0
        for t, x in zip(times, states, strict=True):
            k = design.index(t)
            step = qp.solve(k, x - design.x_ref[k])
            gap = max(gap, abs(step.input[0] - wide_tracker.control(design.times[k], x)[0]))
        gaps.append(gap)
    assert gaps[0] > gaps[1] > gaps[2]
    assert gaps[2] < 0.35 * gaps[0]
    assert gaps[2] < 0.05  # N m, against inputs of several N m


def test_active_constraints_osqp_agrees_with_clarabel(paper_pendulum, paper_tracker):
    """|u| <= 5 binds on the swing-up and a velocity bound below the reference's peak forces
    slack: two solvers, one program."""
    box = Box([-10.0, -4.0], [10.0, 4.0])
    osqp = MpcOptions(0.02, 20, state_box=box, solver="osqp")
    clarabel = dataclasses.replace(osqp, solver="clarabel")
    designs = [design_mpc(paper_pendulum, paper_tracker, o) for o in (osqp, clarabel)]
    assert np.max(np.abs(designs[0].x_ref[:, 1])) > 4.0
    qps = [TrackingQp(d) for d in designs]
    saw_slack = saw_bound = False
    for k in range(0, 110, 11):
        dx0 = np.array([-0.4, 0.6])
        a, b = (qp.solve(k, dx0) for qp in qps)
        assert a.success and b.success
        np.testing.assert_allclose(a.input, b.input, atol=SOLVER_AGREEMENT)
        np.testing.assert_allclose(a.box_slack, b.box_slack, atol=SOLVER_AGREEMENT)
        saw_slack |= a.box_slack > 1e-3
        H, m = designs[0].horizon, 1
        applied = designs[0].u_ref[designs[0].window(k)[:-1]].reshape(-1) + a.solution[:H * m]
        assert np.all(np.abs(applied) <= 5.0 + 1e-6)
        saw_bound |= bool(np.any(np.abs(applied) > 5.0 - 1e-4))
    assert saw_slack and saw_bound


def test_soft_box_holds_when_it_can(paper_pendulum, paper_tracker):
    """A box the unconstrained prediction leaves but a feasible input keeps: the predicted
    states stay inside with zero slack, where the box-free QP's leave it."""
    design = design_mpc(paper_pendulum, paper_tracker, MpcOptions(0.02, 20))
    free = TrackingQp(design).solve(10, np.array([0.3, 0.0]))
    H, n, m = design.horizon, 2, 1
    predicted = free.solution[H * m:H * (m + n)].reshape(H, n) + design.x_ref[
        design.window(10)[1:]]
    upper = np.array([10.0, float(np.max(predicted[:, 1])) - 0.05])
    boxed = design_mpc(paper_pendulum, paper_tracker, MpcOptions(
        0.02, 20, state_box=Box([-10.0, -10.0], upper)))
    step = TrackingQp(boxed).solve(10, np.array([0.3, 0.0]))
    assert step.success and step.box_slack < 1e-6
    states = step.solution[H * m:H * (m + n)].reshape(H, n) + design.x_ref[design.window(10)[1:]]
    assert np.all(states[:, 1] <= upper[1] + 1e-5)


def test_linearized_path_constraint_equals_the_same_bound_as_a_box(paper_pendulum,
                                                                   paper_tracker):
    """h(x, u) = v_max - x_2 >= 0 as a path constraint and x_2 <= v_max as a state box: one
    feasible set, the same solution with zero slack; and a bound no input can keep is
    reported as path slack."""
    x0 = np.array([0.3, 0.0])
    free = design_mpc(paper_pendulum, paper_tracker, MpcOptions(0.02, 20))
    step = TrackingQp(free).solve(10, x0)
    H, n, m = free.horizon, 2, 1
    velocity = step.solution[H * m:H * (m + n)].reshape(H, n)[:, 1] + free.x_ref[
        free.window(10)[1:], 1]
    v_max = float(np.max(velocity)) - 0.05
    box = design_mpc(paper_pendulum, paper_tracker, MpcOptions(
        0.02, 20, state_box=Box([-10.0, -10.0], [10.0, v_max])))
    path = design_mpc(paper_pendulum, paper_tracker, MpcOptions(
        0.02, 20, path_constraints=(PathConstraint("speed", lambda x, u: [v_max - x[1]]),)))
    a, b = TrackingQp(box).solve(10, x0), TrackingQp(path).solve(10, x0)
    assert a.box_slack < 1e-6 and b.path_slack < 1e-6 and b.box_slack == 0.0
    np.testing.assert_allclose(b.input, a.input, atol=SOLVER_AGREEMENT)
    np.testing.assert_allclose(b.solution[:H * (m + n)], a.solution[:H * (m + n)], atol=1e-4)
    tight = design_mpc(paper_pendulum, paper_tracker, MpcOptions(
        0.02, 20, path_constraints=(PathConstraint("speed", lambda x, u: [0.5 - x[1]]),)))
    assert TrackingQp(tight).solve(40, x0).path_slack > 0.1


def test_deviation_bound_is_a_soft_tube(paper_pendulum, paper_tracker):
    """|x - x_ref| <= d on the predicted states: loose, the free solution; tighter than the free
    prediction, held with zero slack; tighter than the first step allows, reported slack."""
    x0 = np.array([0.1, -0.3])
    H, n, m = 20, 2, 1
    free = TrackingQp(design_mpc(paper_pendulum, paper_tracker, MpcOptions(0.02, H))).solve(
        30, x0)
    deviation = np.abs(free.solution[H * m:H * (m + n)].reshape(H, n))
    loose = TrackingQp(design_mpc(paper_pendulum, paper_tracker, MpcOptions(
        0.02, H, deviation_bound=deviation.max(axis=0) * 2))).solve(30, x0)
    np.testing.assert_allclose(loose.input, free.input, atol=SOLVER_AGREEMENT)
    bound = np.array([np.inf, 0.8 * deviation[:, 1].max()])
    held = TrackingQp(design_mpc(paper_pendulum, paper_tracker, MpcOptions(
        0.02, H, deviation_bound=bound))).solve(30, x0)
    assert held.box_slack < 1e-6
    assert np.max(np.abs(held.solution[H * m:H * (m + n)].reshape(H, n)[:, 1])) <= bound[1] + 1e-5
    assert not np.allclose(held.input, free.input, atol=1e-3)
    tight = TrackingQp(design_mpc(paper_pendulum, paper_tracker, MpcOptions(
        0.02, H, deviation_bound=[np.inf, 0.01]))).solve(30, np.array([0.0, -3.0]))
    # |u| <= 5 changes v by at most about 0.8 rad/s per sample: |v - v_ref| <= 0.01 cannot hold
    # at the first step (slack in units of d)
    assert tight.box_slack > 10.0
    with pytest.raises(ParameterError, match="deviation_bound"):
        MpcOptions(0.02, deviation_bound=[0.1, 0.0])


def test_the_warm_start_is_given_to_osqp_only_and_only_when_asked(wide_pendulum, wide_tracker):
    k, dx0 = 30, np.array([0.1, -0.2])
    steps = {}
    for solver, warm in (("osqp", True), ("osqp", False), ("clarabel", True)):
        qp = TrackingQp(design_mpc(wide_pendulum, wide_tracker, MpcOptions(
            0.02, 20, solver=solver, warm_start=warm)))
        first = qp.solve(k, dx0)
        steps[solver, warm] = (first, qp.solve(k + 1, dx0, qp.shifted(first.solution)),
                               qp.solve(k, dx0, np.full(qp.num_variables, np.nan)))
    assert [s.warm_started for s in steps["osqp", True]] == [False, True, False]
    assert not any(s.warm_started for s in steps["osqp", False] + steps["clarabel", True])
    # warm or cold, the same solution to the solver's tolerance
    np.testing.assert_allclose(steps["osqp", True][1].input, steps["osqp", False][1].input,
                               atol=SOLVER_AGREEMENT)


def _program_solve(solver, prog, guess, options):
    result = solver.Solve(prog, guess, options)
    details = result.get_solver_details()
    return result.GetSolution(), getattr(details, "iter", getattr(details, "iterations", -1))


def test_drake_gives_osqp_the_initial_guess_and_clarabel_ignores_it(wide_pendulum, wide_tracker):
    """What MpcOptions.warm_start's docstring says of Drake 1.58, on the MPC's own program:
    OSQP (unpolished, termination checked every iteration) iterates from the guess it is given;
    Clarabel returns bitwise the same solution after the same iterations from any guess."""
    qp = TrackingQp(design_mpc(wide_pendulum, wide_tracker, MpcOptions(0.02, 20)))
    qp.update(30, np.array([0.1, -0.2]))
    far = np.full(qp.num_variables, 5.0)
    osqp, settings = OsqpSolver(), SolverOptions()
    for name, value in {"polishing": 0, "check_termination": 1, "eps_abs": 1e-6,
                        "eps_rel": 1e-6, "max_iter": 20000}.items():
        settings.SetOption(osqp.solver_id(), name, value)
    cold, _ = _program_solve(osqp, qp.prog, None, settings)
    started, _ = _program_solve(osqp, qp.prog, far, settings)
    assert not np.array_equal(cold, started)  # another path of iterates: the guess arrived
    np.testing.assert_allclose(cold, started, atol=1e-3)
    clarabel = ClarabelSolver()
    cold, cold_iterations = _program_solve(clarabel, qp.prog, None, None)
    for guess in (far, cold):
        again, iterations = _program_solve(clarabel, qp.prog, guess, None)
        np.testing.assert_array_equal(again, cold)
        assert iterations == cold_iterations


def test_warm_start_must_be_a_flag():
    with pytest.raises(ParameterTypeError, match="warm_start"):
        MpcOptions(0.02, 20, warm_start="yes")
