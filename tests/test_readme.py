"""The README's examples run as written."""

import re
from pathlib import Path

import numpy as np

HERMITE_SIMPSON_REPLAY_BOUND = 5e-2
README = Path(__file__).resolve().parents[1] / "README.md"


def _example(tag: str) -> str:
    text = README.read_text()
    match = re.search(rf"<!-- readme-example: {tag} -->\s*```python\n(.*?)```", text, re.S)
    assert match, f"README has no example tagged {tag!r}"
    return match.group(1)


def test_add_a_plant_example_runs_and_gives_the_closed_form_lqr():
    namespace: dict = {}
    exec(compile(_example("add-a-plant"), "README.md", "exec"), namespace)
    np.testing.assert_allclose(namespace["K"], [[1.0, np.sqrt(3.0)]], atol=1e-9)
    np.testing.assert_allclose(namespace["A"], [[0, 1], [0, 0]])
    assert namespace["xdot"].shape == (100_000, 2)
    assert namespace["system"].num_input_ports() == 1


def test_quick_start_runs_and_every_sample_converges(capsys):
    namespace: dict = {}
    exec(compile(_example("quick-start"), "README.md", "exec"), namespace)
    assert namespace["outcome"].success_rate == 1.0
    # Hermite-Simpson at N = 20 replays open-loop to ~1e-2 on this unstable plant.
    assert namespace["reference"].replay_final_error < HERMITE_SIMPSON_REPLAY_BOUND
    assert "success 100%" in capsys.readouterr().out


def test_dask_example_runs_as_a_script_and_matches_the_local_pool(tmp_path):
    import os
    import subprocess
    import sys

    script = tmp_path / "dask_example.py"
    script.write_text(_example("dask"))
    root = README.parent
    done = subprocess.run([sys.executable, str(script)], cwd=root, capture_output=True,
                          text=True, timeout=300, env={**os.environ, "PYTHONPATH": str(root)})
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip().endswith("dask LocalCluster (2 workers x 1 thread) 1.0")


def test_tuning_example_names_tau_and_the_proposed_tau_wins(capsys):
    namespace: dict = {}
    exec(compile(_example("tuning"), "README.md", "exec"), namespace)
    assert namespace["diagnostics"].binding == "tau"
    assert not namespace["diagnostics"].initial.wins and namespace["effect"].initial_wins
    assert namespace["effect"].winning > namespace["result"].num_winning
    assert "change tau: (0.005) -> (0.03)" in capsys.readouterr().out
