"""The comparison's MPC tracker: designed along the case's own two-stage tracker.

``mpc`` (the pendulum and the cart-pole cases, ``MPC_CASES``): the MPC of
``systems.mpc`` on the linearization along the case's first LQR variant's reference
(run time, s = 0 at the tube's first node), its S(t) as terminal cost, sampled every
tau (the abstraction's sampling time: the same sample-and-hold as ABCD), the input box
hard, the tube |x - x_ref(s)| <= delta soft (``MpcOptions.deviation_bound``) and for
the cart-pole the track |p| <= 1.5 m as a soft path constraint; Clarabel. Its runs are
the expensive ones (a QP every sample), so it runs from the first ``MPC_RUNS`` initial
states only, the same for every class, and its worst-case search stops after fewer
simulations (``MPC_WORST_EVALUATIONS``; the worst-case table counts them).
"""

from __future__ import annotations

import time

import numpy as np

from studies.harness.metadata import resident_mb
from systems.mpc import MpcDesign, MpcOptions, design_mpc
from systems.trajopt.catalog import cart_pole_track_constraint

MPC = "mpc"
MPC_CASES = {"pendulum_w": 20, "cart_pole_w": 10}
"""The cases with an MPC, and its horizon H in samples (the cart-pole's 10 samples of tau are
0.4 s, twice its tube's window; the benchmark measures H = 30 at dt = 0.02 s)."""
MPC_RUNS = {True: 3, False: 5}
"""Initial states of the MPC's runs (quick, full): the first of the case's."""
MPC_WORST_EVALUATIONS = {True: 12, False: 12}
"""Simulations of the MPC's worst-case search (quick, full): fewer than the others'."""


def mpc_path_constraints(case) -> tuple:
    """The problem's path constraints the MPC softens: the cart-pole's track."""
    return (cart_pole_track_constraint(),) if case.plant.name == "cart_pole_sdf" else ()


def design_case_mpc(case, tracker, lqr_name: str) -> tuple[dict, MpcDesign]:
    """(record, design) of the case's MPC along ``tracker`` (the LQR variant ``lqr_name``)."""
    horizon = MPC_CASES[case.name]
    options = MpcOptions(case.tau, horizon, deviation_bound=case.tube.delta,
                         path_constraints=mpc_path_constraints(case))
    before = resident_mb()
    start = time.perf_counter()
    design = design_mpc(case.plant, tracker, options)
    design_s = time.perf_counter() - start
    stored = sum(getattr(design, name).nbytes for name in (
        "times", "x_ref", "u_ref", "Ad", "Bd", "c", "S", "path_value", "path_state_jacobian",
        "path_input_jacobian"))
    constraints = "the tube |x - x_ref| <= delta" + (
        " and the track |p| <= 1.5 m" if options.path_constraints else "")
    return {"case": case.name, "controller": MPC, "design_s": design_s,
            "rss_before_mb": before, "peak_rss_mb": None, "rss_after_mb": resident_mb(),
            "fresh_process": False, "stored_bytes": int(stored), "horizon": horizon,
            "note": f"MPC along {lqr_name}'s reference and S(t): dt = tau = {case.tau:g} s, "
                    f"H = {horizon}, |u| box hard, {constraints} soft, {options.solver}"}, design


def mpc_guarantee(mc) -> str:
    """What the MPC claims: nothing beyond its runs (a QP per sample, no certificate)."""
    failures = int(np.nansum(mc.metric("failed_solves"))) if "failed_solves" in \
        mc.metric_names else 0
    return f"none (sampled runs only); failed solves in the vertex runs: {failures}"
