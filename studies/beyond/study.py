"""Beyond the paper: the whole pipeline on plants the paper does not have, as Drake users have them.

Every plant comes from what a Drake user already has, through the public
constructors, and is then used as any other ``Plant``:

- **cart-pole** from ``package://drake/examples/multibody/cart_pole/cart_pole.sdf``
  (``Plant.from_multibody``; m_cart 10 kg, m_pole 1 kg, l 0.5 m, checked
  against the textbook equations): swing-up references by multiple shooting
  and collocation, fixed and free t_f, with multi-start; the two-stage tracker
  saturated at the actuator limit the SDF does not have (imposed: |F| <= 80 N);
  Monte-Carlo from many initial states (per-state box half-widths, the track
  |p| <= 1.5 m judged on every step); a sampled region of attraction; and a
  4-D abstraction-based reach-avoid controller in a tube around the upright
  over the end of the swing-up, under a bounded disturbance, with the growth
  bound derived (no hand L(u)), refined to the lookup LeafSystem, checked by
  ``verify_controller`` and by disturbed Drake closed loops from many winning
  cells, and handed over to the stage-1 LQR in its goal box
  (``studies.beyond.cart_pole``, ``studies.beyond.abstraction``);
- **acrobot**, Drake's ``AcrobotPlant`` (``Plant.from_system``) and
  ``Acrobot.urdf`` (``Plant.from_multibody``), checked to agree: a swing-up,
  the tracker, Monte-Carlo on both plants (``studies.beyond.acrobot``);
- **quadrotor**, Drake's ``QuadrotorPlant`` (12 states): a point-to-point
  reference, the stage-1 LQR and the tracker in closed loop, and the
  abstraction refused as it should be (``studies.beyond.quadrotor``);
- Drake's ``PendulumPlant`` with the paper's Table 2.1 parameters: its
  derived growth bound beside the paper's hand-written eq. (4.3.1).

Quick mode (the tests) shrinks the run counts, the multi-starts and the tube;
every part still runs. Figures: references (states, inputs), closed-loop
runs, the cart-pole funnel, the 4-D closed loops in their tube.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.examples import PendulumPlant

from studies.beyond.abstraction import run_abstraction
from studies.beyond.acrobot import run_acrobot
from studies.beyond.cart_pole import run_cart_pole
from studies.beyond.common import monte_carlo_table, reference_table, sizes
from studies.beyond.quadrotor import run_quadrotor
from studies.harness.cli import study_main
from studies.harness.config import StudyConfig
from studies.harness.results import StudyResult
from systems.box import Box
from systems.plants import Pendulum, Plant

NAME = "beyond"
TITLE = ("Beyond the paper: cart-pole (SDF), acrobot (AcrobotPlant, URDF) and quadrotor "
         "through the pipeline")

PENDULUM_BOX = ((np.pi - 0.5, -2.0), (np.pi + 0.5, 2.0))
"""A state box around the upright where eq. (4.3.1) and the derived bound are compared."""
PENDULUM_AGREEMENT = 1e-12
BOUND_AGREEMENT = 1e-9


def run(config: StudyConfig) -> StudyResult:
    result = StudyResult(NAME, TITLE)
    result.summary = (
        "The whole pipeline on plants the paper does not have, built from Drake models: the "
        "cart-pole (SDF), the acrobot (AcrobotPlant, URDF) and the quadrotor. Measured: "
        "references by multi-start, closed-loop Monte-Carlo of the two-stage trackers, a "
        "sampled region of attraction, and a 4-D abstraction-based reach-avoid controller for "
        "the cart-pole; judged by each run's success and each controller's guarantee.")
    out = config.study_dir(NAME)
    size = sizes(config.quick)
    tables = (reference_table(), monte_carlo_table())
    result.notes.append(f"seed {config.seed}; {'quick' if config.quick else 'full'} sizes: "
                        f"{size}")
    cart_pole = run_cart_pole(config, size, out, result, tables)
    run_abstraction(config, size, out, result, cart_pole)
    run_acrobot(config, size, out, result, tables)
    run_quadrotor(config, size, out, result, tables)
    _pendulum_plant(result)
    result.tables[:0] = [part for table in tables for part in table.tables()]
    return result


def _pendulum_plant(result: StudyResult) -> None:
    """Drake's PendulumPlant with Table 2.1: our f, and its derived L beside eq. (4.3.1)."""

    system = PendulumPlant()
    context = system.CreateDefaultContext()
    parameters = system.get_mutable_parameters(context)
    parameters.set_mass(1.0)  # Table 2.1: m = 1 kg, l = 0.5 m, b = 0.1, g = 9.8
    parameters.set_length(0.5)
    parameters.set_damping(0.1)
    parameters.set_gravity(9.8)
    drake = Plant.from_system(system, context, state_names=("theta", "theta_dot"))
    ours = Pendulum()
    rng = np.random.default_rng(0)
    X = rng.uniform(-2 * np.pi, 2 * np.pi, (1000, 2))
    U = rng.uniform(-5.0, 5.0, (1000, 1))
    gap = float(np.max(np.abs(drake.f_batch(X, U) - ours.f_batch(X, U))))
    result.check(f"PendulumPlant (Table 2.1 parameters) gives our pendulum's f to "
                 f"{PENDULUM_AGREEMENT:.0e}", gap <= PENDULUM_AGREEMENT, f"max |difference| "
                 f"{gap:.1e}")
    box = Box(*PENDULUM_BOX)
    hand = ours.growth_bound_matrix([0.0], box)
    derived = drake.derived_growth_bound_matrix(Box([-5.0], [5.0]), box)
    for (i, j), name in (((1, 0), "L_21 = (g/l) max|cos theta|"), ((1, 1), "L_22 = -b/(m l^2)")):
        result.compare("pendulum L(u), eq. 4.3.1 (hand) vs derived from Drake's PendulumPlant",
                       f"{name} over theta in pi +- 0.5", float(hand[i, j]), float(derived[i, j]))
    result.check("PendulumPlant's derived L equals the paper's hand bound (eq. 4.3.1)",
                 np.allclose(derived, hand, rtol=BOUND_AGREEMENT, atol=BOUND_AGREEMENT),
                 f"derived {derived.round(6).tolist()}, hand {hand.round(6).tolist()}")


def main(argv: Sequence[str] | None = None) -> int:
    return study_main(NAME, TITLE, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
