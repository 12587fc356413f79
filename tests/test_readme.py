"""The README's examples run as written: every block tagged ``<!-- readme-example: NAME -->``.

Each example runs in a fresh namespace, except those listed in ``CONTINUES``,
which continue another example's namespace (the README says so beside them).
Examples with known results get their results checked too.
"""

import contextlib
import io
import re
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.timeout(600)  # a hang guard (the examples take seconds)

HERMITE_SIMPSON_REPLAY_BOUND = 5e-2
SPEED_LIMIT = 5.0
CART_POLE_FORCE_LIMIT = 80.0
README = Path(__file__).resolve().parents[1] / "README.md"
TAG = re.compile(r"<!-- readme-example: ([\w-]+) -->\s*```python\n(.*?)```", re.S)
CONTINUES = {"cart-pole-abstraction": "cart-pole-sdf"}
"""Example -> the example whose namespace it continues."""
SCRIPTS = {"dask"}
"""Examples run as a script in their own process (a Dask LocalCluster leaves threads behind)."""


def _examples() -> dict[str, str]:
    examples = {}
    for name, code in TAG.findall(README.read_text()):
        assert name not in examples, f"README tags two examples {name!r}"
        examples[name] = code
    return examples


_namespaces: dict[str, dict] = {}


def _run(name: str) -> dict:
    """The namespace after running example ``name`` (and what it continues), cached; what it
    printed is under the key ``PRINTED``."""
    if name not in _namespaces:
        namespace = dict(_run(CONTINUES[name])) if name in CONTINUES else {}
        printed = io.StringIO()
        with contextlib.redirect_stdout(printed):
            exec(compile(_examples()[name], f"README.md:{name}", "exec"), namespace)
        namespace["PRINTED"] = printed.getvalue()
        _namespaces[name] = namespace
    return _namespaces[name]


def test_readme_has_the_examples_its_tests_check():
    assert {"quick-start", "add-a-plant", "add-a-plant-from-drake", "cart-pole-sdf",
            "cart-pole-abstraction"} <= set(_examples())
    assert set(CONTINUES.values()) <= set(_examples())


@pytest.mark.parametrize("name", sorted(set(_examples()) - SCRIPTS))
def test_every_example_runs(name):
    assert _run(name)


def test_add_a_plant_example_gives_the_closed_form_lqr():
    namespace = _run("add-a-plant")
    np.testing.assert_allclose(namespace["K"], [[1.0, np.sqrt(3.0)]], atol=1e-9)
    np.testing.assert_allclose(namespace["A"], [[0, 1], [0, 0]])
    assert namespace["xdot"].shape == (100_000, 2)
    assert namespace["system"].num_input_ports() == 1


def test_quick_start_solves_its_own_problem_and_every_sample_converges():
    namespace = _run("quick-start")
    reference = namespace["reference"]
    assert reference.quality == "solved", reference.quality_detail
    assert namespace["outcome"].success_rate == 1.0
    # Hermite-Simpson at N = 20 replays open-loop to ~1e-2 on this unstable plant.
    assert reference.replay_final_error < HERMITE_SIMPSON_REPLAY_BOUND
    assert namespace["problem"].free_final_time and 1.0 <= reference.t_f <= 5.0
    # The speed limit holds on a dense sampling, not only where it was imposed.
    assert reference.path_violation <= 0.0 and namespace["speed"] <= SPEED_LIMIT
    assert namespace["PRINTED"].startswith("solved") and "success 100%" in namespace["PRINTED"]


def test_cart_pole_example_swings_up_within_the_imposed_limit():
    namespace = _run("cart-pole-sdf")
    reference, outcome = namespace["reference"], namespace["outcome"]
    assert namespace["cart_pole"].n == 4 and namespace["cart_pole"].m == 1
    assert reference.quality == "solved", reference.quality_detail
    np.testing.assert_allclose(reference.x_final, [0.0, np.pi, 0.0, 0.0], atol=1e-6)
    assert np.max(np.abs(reference.inputs)) <= 70.0 + 1e-6
    assert namespace["tracker"].input_upper[0] == CART_POLE_FORCE_LIMIT
    assert outcome.success_rate == 1.0 and outcome.num_errors == 0
    assert "success 100%" in namespace["PRINTED"]


def test_cart_pole_abstraction_example_wins_from_the_reference_and_verifies():
    namespace = _run("cart-pole-abstraction")
    controller, check = namespace["controller"], namespace["check"]
    assert not namespace["cart_pole"].has_growth_bound  # the derived L(u) was used
    assert controller.lookup(namespace["tube"].node_states[:1])[2][0] > 0
    assert check.checked == 300 and check.violations == 0, check.summary()
    assert namespace["lookup"].num_input_ports() == 1


def test_dask_example_runs_as_a_script_and_matches_the_local_pool(tmp_path):
    import os
    import subprocess
    import sys

    script = tmp_path / "dask_example.py"
    script.write_text(_examples()["dask"])
    root = README.parent
    done = subprocess.run([sys.executable, str(script)], cwd=root, capture_output=True,
                          text=True, timeout=300, env={**os.environ, "PYTHONPATH": str(root)})
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip().endswith("dask LocalCluster (2 workers x 1 thread) 1.0")


def test_tuning_example_names_tau_and_the_proposed_tau_wins():
    namespace = _run("tuning")
    assert namespace["diagnostics"].binding == "tau"
    assert not namespace["diagnostics"].initial.wins and namespace["effect"].initial_wins
    assert namespace["effect"].winning > namespace["result"].num_winning
    assert "change tau: (0.005) -> (0.03)" in namespace["PRINTED"]
