"""Benchmark: plants from Drake models -- the compiled evaluator's speed, the derived growth bound.

``python -m studies.bench.plants [--quick]`` measures

1. the vectorized evaluator compiled from Expressions (``Plant.from_symbolic``
   of each plant's own symbolic f) against today's hand-written ``f_batch`` on
   10^6 random points (10^5 in quick mode): median of ``REPEATS`` runs of each,
   interleaved, and the ratio of the medians measured in the same run. The
   paper's plants (pendulum, 3-state system, unicycle) and SCOTS's vehicle,
   plus the cart-pole of ``cart_pole.sdf`` against its textbook equations in
   numpy;
2. the derived growth bound L(u) beside the hand-written one (the paper's
   eq. 4.3.1 and its unicycle and 3-state bounds, SCOTS's vehicle) on a few
   boxes, and for plants without a hand bound (cart-pole, acrobot, quadrotor)
   its ratio to the largest sampled |Jacobian| entry (how loose, and that it
   is sound), without and with ``splits``;
3. what each constructor costs.

It writes ``results/benchmarks/plants.json``.
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence

import numpy as np
from pydrake.examples import AcrobotPlant, PendulumPlant, QuadrotorPlant

from studies.harness.cli import study_main
from studies.harness.config import StudyConfig
from studies.harness.metadata import environment_metadata
from studies.harness.results import StudyResult, Table
from systems.box import Box
from systems.plants import Nonlinear3D, Pendulum, Plant, Unicycle
from systems.plants.acrobot import ACROBOT_URL as ACROBOT
from systems.plants.acrobot import acrobot_system, acrobot_urdf
from systems.plants.cart_pole import CART_POLE_URL as CARTPOLE
from systems.plants.cart_pole import SDF_PARAMETERS, cart_pole_sdf, cart_pole_vector_field
from systems.plants.quadrotor import quadrotor, quadrotor_hover_force
from systems.plants.scots_vehicle import ScotsVehicle

NAME = "bench_plants"
TITLE = "Benchmark: plants from Drake models (compiled evaluator, derived growth bound)"

POINTS, QUICK_POINTS = 10**6, 10**5
REPEATS = 7
SPEED_TARGET = 1.25
"""Full mode: the compiled evaluator must be within 25% of the hand-written one (median ratio)."""
AGREEMENT = 1e-12
LOOSE_BY = 1.10  # the issue: the derived bound equals or is within 10% of the hand one
SAMPLES = 5000


def _cart_pole_textbook(x, u):
    """The textbook cart-pole with cart_pole.sdf's parameters (m_c = 10, m_p = 1, l = 0.5,
    g = 9.81), numpy, hand-written (``systems.plants.cart_pole``)."""
    return cart_pole_vector_field(x, u, SDF_PARAMETERS)


def _evaluator_pairs():
    """(name, hand-written plant, compiled plant) of the same vector field."""

    pairs = []
    for hand in (Pendulum(), Nonlinear3D(), Unicycle(), ScotsVehicle()):
        x, u, f = hand.symbolic_dynamics
        pairs.append((hand.name, hand, Plant.from_symbolic(x, u, f, name=hand.name)))
    textbook = Plant("cart_pole_textbook", _cart_pole_textbook, ("x", "theta", "xdot",
                                                                 "thetadot"), ("force",),
                     Box([-np.inf], [np.inf]))
    pairs.append(("cart_pole (cart_pole.sdf)", textbook, Plant.from_multibody(CARTPOLE)))
    return pairs


def _interleaved(functions, repeats: int) -> list[float]:
    """Median CPU time of each function, runs interleaved so that load affects all alike.

    CPU time of this process (``time.process_time``): numpy runs these operations on
    one thread, and other processes on the shared cores then disturb it less than
    wall time.
    """
    times = [[] for _ in functions]
    for _ in range(repeats):
        for k, function in enumerate(functions):
            start = time.process_time()
            function()
            times[k].append(time.process_time() - start)
    return [float(np.median(t)) for t in times]


def evaluator_records(points: int, rng: np.random.Generator) -> list[dict]:
    records = []
    for name, hand, compiled in _evaluator_pairs():
        X = rng.uniform(-1.0, 1.0, (points, hand.n)) * [3.0] * hand.n
        U = rng.uniform(-0.9, 0.9, (points, hand.m))
        difference = np.max(np.abs(compiled.f_batch(X, U) - hand.f_batch(X, U))
                            / (1.0 + np.abs(hand.f_batch(X, U))))
        hand_s, compiled_s = _interleaved([lambda h=hand, X=X, U=U: h.f_batch(X, U),
                                           lambda c=compiled, X=X, U=U: c.f_batch(X, U)],
                                          REPEATS)
        records.append({"plant": name, "points": points, "hand_s": hand_s,
                        "compiled_s": compiled_s, "ratio": compiled_s / hand_s,
                        "max_relative_difference": float(difference),
                        "source_lines": compiled.compiled_vector_field().source.count("\n")})
    return records


def _hand_cases():
    pendulum, nonlinear3d, unicycle, vehicle = Pendulum(), Nonlinear3D(), Unicycle(), \
        ScotsVehicle()
    return [
        ("pendulum", pendulum, "X = [-2, 4] x [-3, 1] (eq. 4.3.1)", Box([-2, -3], [4, 1]), [0.0]),
        ("pendulum", pendulum, "tube cell near the top", Box([2.9, 0.4], [2.92, 0.42]), [2.0]),
        ("nonlinear3d", nonlinear3d, "[-4, 1]^3", Box([-4] * 3, [1] * 3), [0.5]),
        ("nonlinear3d", nonlinear3d, "small box", Box([0.1, -0.2, 0.3], [0.2, -0.1, 0.4]),
         [0.0]),
        ("unicycle", unicycle, "tube box, heading near pi/2",
         Box([-0.2, 0.0, 1.4], [0.2, 10.0, 1.7]), [1.0, 0.3]),
        ("unicycle", unicycle, "all headings", Box([-1, -1, -np.pi], [1, 1, np.pi]), [2.4, 0.0]),
        ("scots_vehicle", vehicle, "X of vehicle.cc", vehicle.state_box, [0.6, -0.3]),
        ("scots_vehicle", vehicle, "headings [0, 0.3]", Box([0, 0, 0], [10, 10, 0.3]),
         [0.6, -0.3]),
    ]


def hand_bound_records() -> list[dict]:
    records = []
    for name, plant, label, box, u in _hand_cases():
        hand = plant.growth_bound_matrix(u, box)
        plant.derived_growth_bound()  # built once per plant: the symbolic Jacobian
        start = time.perf_counter()
        derived = plant.derived_growth_bound_matrix(u, box)
        elapsed = time.perf_counter() - start
        nonzero = np.abs(hand) > 0
        excess = np.max(np.where(nonzero, (derived - hand) / np.where(nonzero, np.abs(hand), 1),
                                 np.abs(derived)))
        records.append({"plant": name, "box": label, "u": list(u), "hand": hand.tolist(),
                        "derived": derived.tolist(), "max_relative_excess": float(excess),
                        "derived_ms": 1e3 * elapsed})
    return records


def _loose_cases():
    cart_pole, acrobot, acrobot_plant = cart_pole_sdf(), acrobot_urdf(), acrobot_system()
    drone = quadrotor()
    hover = np.full(4, quadrotor_hover_force())
    return [
        ("cart_pole (sdf)", cart_pole, "all angles", Box([-1, -np.pi, -2, -2], [1, np.pi, 2, 2]),
         [3.0]),
        ("cart_pole (sdf)", cart_pole, "upright +-0.3",
         Box([-1, np.pi - 0.3, -1, -1], [1, np.pi + 0.3, 1, 1]), [3.0]),
        ("acrobot (urdf)", acrobot, "upright +-0.3",
         Box([np.pi - 0.3, -0.3, -1, -1], [np.pi + 0.3, 0.3, 1, 1]), [2.0]),
        ("acrobot (AcrobotPlant)", acrobot_plant, "upright +-0.3",
         Box([np.pi - 0.3, -0.3, -1, -1], [np.pi + 0.3, 0.3, 1, 1]), [2.0]),
        ("quadrotor (QuadrotorPlant)", drone, "near hover",
         Box([-0.5] * 3 + [-0.2] * 3 + [-0.5] * 6, [0.5] * 3 + [0.2] * 3 + [0.5] * 6), hover),
    ]


def looseness_records(rng: np.random.Generator, quick: bool) -> list[dict]:
    records = []
    for name, plant, label, box, u in _loose_cases():
        X = box.sample(rng, SAMPLES if not quick else SAMPLES // 5)
        sampled = np.max([np.abs(plant.jacobians(x, u)[0]) for x in X], axis=0)
        signed = np.max([np.diag(plant.jacobians(x, u)[0]) for x in X[:200]], axis=0)
        record = {"plant": name, "box": label, "u": list(np.asarray(u, dtype=float))}
        plant.derived_growth_bound()  # built once per plant: the symbolic Jacobian
        for splits in (1, 4):
            start = time.perf_counter()
            derived = plant.derived_growth_bound_matrix(u, box, splits=splits)
            record[f"derived_ms_splits{splits}"] = 1e3 * (time.perf_counter() - start)
            off = ~np.eye(plant.n, dtype=bool)
            sound = bool(np.all(derived[off] >= sampled[off])
                         and np.all(np.diag(derived) >= signed))
            present = off & (sampled > 1e-9)
            record[f"ratio_splits{splits}"] = float(np.max(derived[present] / sampled[present]))
            record[f"sound_splits{splits}"] = sound
        records.append(record)
    return records


def constructor_records() -> list[dict]:
    cases = [("from_multibody(cart_pole.sdf)", lambda: Plant.from_multibody(CARTPOLE)),
             ("from_multibody(Acrobot.urdf)", lambda: Plant.from_multibody(ACROBOT)),
             ("from_system(PendulumPlant)", lambda: Plant.from_system(PendulumPlant())),
             ("from_system(AcrobotPlant)", lambda: Plant.from_system(AcrobotPlant())),
             ("from_system(QuadrotorPlant)", lambda: Plant.from_system(QuadrotorPlant()))]
    records = []
    for label, make in cases:
        start = time.perf_counter()
        plant = make()
        records.append({"constructor": label, "n": plant.n, "m": plant.m,
                        "seconds": time.perf_counter() - start,
                        "source_lines": plant.compiled_vector_field().source.count("\n")})
    return records


def run(config: StudyConfig) -> StudyResult:
    points = QUICK_POINTS if config.quick else POINTS
    config.report("plants benchmark", 0, 4)
    evaluator = evaluator_records(points, config.rng(0))
    config.report("plants benchmark", 1, 4)
    hand = hand_bound_records()
    config.report("plants benchmark", 2, 4)
    loose = looseness_records(config.rng(1), config.quick)
    config.report("plants benchmark", 3, 4)
    constructors = constructor_records()
    config.report("plants benchmark", 4, 4)
    record = {"evaluator": evaluator, "hand_vs_derived": hand, "derived_vs_sampled": loose,
              "constructors": constructors, "repeats": REPEATS, "quick": config.quick,
              "metadata": environment_metadata(config.seed)}
    path = config.study_dir("benchmarks") / "plants.json"
    path.write_text(json.dumps(record, indent=2))
    result = _tables(record, config.quick)
    result.notes.append(f"written: {path}")
    return result


def _tables(record: dict, quick: bool) -> StudyResult:
    result = StudyResult(NAME, TITLE)
    result.summary = (
        "Plants from Drake models: the vectorized evaluator compiled from symbolic Expressions "
        "against the hand-written f_batch (paper plants, SCOTS's vehicle, cart-pole), the "
        "derived growth bound L(u) beside the hand-written one or the sampled Jacobian, and "
        "what each constructor costs. Judged by agreement of the evaluators and by the "
        "derived bound being sound.")
    evaluator = record["evaluator"]
    result.tables.append(Table(
        f"f_batch on {evaluator[0]['points']:,} points: hand-written vs compiled from "
        f"Expressions (CPU time, median of {REPEATS}, interleaved)",
        ["plant", "hand [ms]", "compiled [ms]", "compiled / hand", "max rel. difference",
         "source lines"],
        [[r["plant"], 1e3 * r["hand_s"], 1e3 * r["compiled_s"], r["ratio"],
          r["max_relative_difference"], r["source_lines"]] for r in evaluator],
        note="The cart-pole's 'hand' evaluator is its textbook equations written in numpy; "
             "its compiled one comes from cart_pole.sdf (MultibodyPlant)."))
    result.tables.append(Table(
        "Growth bound L(u): hand-written beside derived (interval arithmetic on the Jacobian)",
        ["plant", "box", "u", "hand L", "derived L", "max rel. excess",
         "derived, per call [ms]"],
        [[r["plant"], r["box"], _matrix_text(r["u"]), _matrix_text(r["hand"]),
          _matrix_text(r["derived"]), r["max_relative_excess"], r["derived_ms"]]
         for r in record["hand_vs_derived"]],
        note="max rel. excess = max over entries of (derived - hand) / |hand| (< 0: the derived "
             "one is tighter; SCOTS's vehicle bound holds on every heading box)."))
    result.tables.append(Table(
        "Derived L(u) / largest sampled |Jacobian| entry (plants without a hand bound)",
        ["plant", "box", "ratio", "sound", "per call [ms]", "ratio splits=4", "sound",
         "per call, splits=4 [ms]"],
        [[r["plant"], r["box"], r["ratio_splits1"], r["sound_splits1"], r["derived_ms_splits1"],
          r["ratio_splits4"], r["sound_splits4"], r["derived_ms_splits4"]]
         for r in record["derived_vs_sampled"]],
        note="ratio: max over off-diagonal entries of derived / sampled max (>= 1 by soundness; "
             "closer to 1 is tighter), sampled at uniform random points of the box."))
    result.tables.append(Table(
        "Constructors", ["constructor", "n", "m", "build [s]", "source lines"],
        [[r["constructor"], r["n"], r["m"], r["seconds"], r["source_lines"]]
         for r in record["constructors"]]))
    _checks(result, record, quick)
    return result


def _checks(result: StudyResult, record: dict, quick: bool) -> None:
    for r in record["evaluator"]:
        difference = r["max_relative_difference"]
        result.check(f"{r['plant']}: compiled f equals the hand-written f",
                     difference <= AGREEMENT, f"{difference:.1e}")
        if not quick and r["plant"] in ("pendulum", "nonlinear3d", "unicycle", "scots_vehicle"):
            result.check(f"{r['plant']}: compiled f_batch within {SPEED_TARGET}x of the hand one",
                         r["ratio"] <= SPEED_TARGET, f"ratio {r['ratio']:.3f}")
    for r in record["hand_vs_derived"]:
        result.check(f"{r['plant']} ({r['box']}): derived L within 10% of the hand one",
                     r["max_relative_excess"] <= LOOSE_BY - 1.0, f"{r['max_relative_excess']:.1e}")
    for r in record["derived_vs_sampled"]:
        result.check(f"{r['plant']} ({r['box']}): derived L above every sampled entry",
                     r["sound_splits1"] and r["sound_splits4"])


def _matrix_text(values) -> str:
    array = np.atleast_1d(np.asarray(values, dtype=float))
    if array.ndim == 1:
        return "[" + ", ".join(f"{v:.4g}" for v in array) + "]"
    return "[" + "; ".join(", ".join(f"{v:.4g}" for v in row) for row in array) + "]"


def main(argv: Sequence[str] | None = None) -> int:
    return study_main(NAME, TITLE, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
