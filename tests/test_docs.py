"""The documentation's examples run as written, its links resolve, and its prose quotes no
measurement.

Every ```python block of README.md and docs/**/*.md is an example: the line before it is a
marker ``<!-- example: NAME -->`` (a block without one fails the test, so none escapes).
Each example runs in a fresh namespace, except one marked ``<!-- example: NAME, continues
OTHER -->``, which continues the namespace of OTHER (the page says so beside it); one marked
``<!-- example: NAME, run as a script -->`` runs as a script in its own process (a Dask
LocalCluster spawns workers and leaves threads behind). Blocks of other languages (``sh``, a
plain fence) are shown, not run. Examples with known results get their results checked too.
"""

import contextlib
import io
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from studies.harness.metadata import environment_metadata
from studies.harness.report import README_BEGIN, README_END, RESULTS_PAGE, update_readme
from studies.harness.results import Check, StudyResult
from tests.measurements import measurements

pytestmark = pytest.mark.timeout(600)  # a hang guard (the examples take seconds)

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
GENERATED = DOCS / "results.md"
"""Written by ``python -m studies --update-readme``: no hand-written prose, no examples."""
README_MAX_LINES = 250
HERMITE_SIMPSON_REPLAY_BOUND = 5e-2
SPEED_LIMIT = 5.0
CART_POLE_FORCE_LIMIT = 80.0

FENCE = re.compile(r"^```(\w*)\n(.*?)^```$", re.S | re.M)
MARKER = re.compile(r"<!-- example: ([\w-]+)((?:, [\w -]+)*) -->\s*\Z")
CONTINUES, SCRIPT = "continues ", "run as a script"
"""The marker's flags."""
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


def _pages() -> list[Path]:
    return [README, *sorted(DOCS.rglob("*.md"))]


def _label(page: Path) -> str:
    return page.relative_to(ROOT).as_posix()


def _blocks(page: Path) -> list[tuple[str, str, str]]:
    """(language, code, the text before the block) of every fenced block of ``page``."""
    text = page.read_text()
    return [(m.group(1), m.group(2), text[:m.start()]) for m in FENCE.finditer(text)]


def _collect() -> dict[str, dict]:
    """name -> {"code", "page", "continues", "script"} of every example of every page."""
    examples = {}
    for page in _pages():
        for language, code, before in _blocks(page):
            if language not in ("python", "py"):
                continue
            marker = MARKER.search(before)
            assert marker, f"{_label(page)}: a python block without <!-- example: NAME -->:\n" \
                           f"{code[:200]}"
            name, flags = marker.group(1), [f.strip() for f in marker.group(2).split(",") if f]
            assert name not in examples, f"{_label(page)}: a second example named {name!r}"
            continues = [f.removeprefix(CONTINUES) for f in flags if f.startswith(CONTINUES)]
            unknown = [f for f in flags if f != SCRIPT and not f.startswith(CONTINUES)]
            assert not unknown, f"{_label(page)}: example {name!r} has unknown flags {unknown}"
            examples[name] = {"code": code, "page": _label(page),
                              "continues": continues[0] if continues else None,
                              "script": SCRIPT in flags}
    return examples


EXAMPLES = _collect()
_namespaces: dict[str, dict] = {}


def _run(name: str) -> dict:
    """The namespace after running example ``name`` (and what it continues), cached; what it
    printed is under the key ``PRINTED``."""
    if name not in _namespaces:
        example = EXAMPLES[name]
        namespace = dict(_run(example["continues"])) if example["continues"] else {}
        printed = io.StringIO()
        with contextlib.redirect_stdout(printed):
            exec(compile(example["code"], f"{example['page']}:{name}", "exec"), namespace)
        namespace["PRINTED"] = printed.getvalue()
        _namespaces[name] = namespace
    return _namespaces[name]


_printed: dict[str, str] = {}


def _run_script(name: str) -> str:
    """What example ``name`` printed, run as a script from the repository's root (cached)."""
    if name not in _printed:
        with tempfile.TemporaryDirectory() as directory:
            script = Path(directory) / f"example_{name.replace('-', '_')}.py"  # dask.py: shadows
            script.write_text(EXAMPLES[name]["code"])
            done = subprocess.run([sys.executable, str(script)], cwd=ROOT, capture_output=True,
                                  text=True, timeout=300,
                                  env={**os.environ, "PYTHONPATH": str(ROOT)})
        assert done.returncode == 0, done.stderr[-2000:]
        _printed[name] = done.stdout
    return _printed[name]


# -- every example ------------------------------------------------------------------------------


def test_the_pages_have_the_examples_their_tests_check():
    assert {"quick-start", "add-a-plant", "add-a-plant-from-drake", "cart-pole-sdf",
            "cart-pole-abstraction", "dask", "tuning", "animation", "abstraction-on-an-executor",
            "every-method", "monte-carlo", "file-format", "conventions",
            "main-job-list", "lqg-pendulum", "lqg-save", "mpc-pendulum"} <= set(EXAMPLES)
    assert EXAMPLES["quick-start"]["page"] == "README.md"
    for name, example in EXAMPLES.items():
        assert example["continues"] is None or example["continues"] in EXAMPLES, name


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(n for n, e in EXAMPLES.items() if not e["script"]))
def test_every_example_runs(name):
    assert _run(name)


@pytest.mark.parametrize("name", sorted(n for n, e in EXAMPLES.items() if e["script"]))
def test_every_script_example_runs(name):
    assert _run_script(name) is not None


# -- what the examples say they give -----------------------------------------------------------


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


def test_add_a_plant_example_gives_the_closed_form_lqr():
    namespace = _run("add-a-plant")
    np.testing.assert_allclose(namespace["K"], [[1.0, np.sqrt(3.0)]], atol=1e-9)
    np.testing.assert_allclose(namespace["A"], [[0, 1], [0, 0]])
    assert namespace["xdot"].shape == (100_000, 2)
    assert namespace["system"].num_input_ports() == 1


def test_plants_from_drake_example_gives_a_sound_derived_bound():
    from systems.plants import Pendulum

    namespace = _run("add-a-plant-from-drake")
    cart_pole, L, L_cell = namespace["cart_pole"], namespace["L"], namespace["L_cell"]
    assert namespace["quadrotor"].n == 12 and namespace["pendulum"].n == 2
    box = namespace["upright"]
    off = ~np.eye(4, dtype=bool)
    for x in box.sample(np.random.default_rng(0), 200):
        A, _ = cart_pole.jacobians(x, [3.0])
        assert np.all(np.abs(A[off]) <= L[off]) and np.all(np.diag(A) <= np.diag(L))
    at_3 = cart_pole.derived_growth_bound_matrix([3.0], box, splits=4)
    assert np.all(L_cell >= at_3)  # the cell [2.5, 3.5] contains u = 3
    np.testing.assert_allclose(namespace["pendulum"].f([0.3, 0.2], [1.0]),
                               Pendulum().f([0.3, 0.2], [1.0]), rtol=1e-12)


def test_every_method_solves_the_papers_swing_up_and_the_saved_reference_loads():
    namespace = _run("every-method")
    assert [r.quality for r in namespace["references"]] == ["solved"] * 4
    again, first = namespace["again"], namespace["references"][0]
    np.testing.assert_array_equal(again.states, first.states)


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


def test_monte_carlo_example_records_the_judges_error_and_keeps_the_rest():
    verdicts, error = _run_script("monte-carlo").strip().splitlines()[:2]
    assert verdicts == f"{['success'] * 3 + ['error'] + ['success'] * 4} 0.875"
    assert error == "3 judge"


@pytest.mark.slow
def test_dask_example_runs_as_a_script_and_matches_the_local_pool():
    printed = _run_script("dask")
    assert printed.strip().endswith("dask LocalCluster (2 workers x 1 thread) 1.0")


def test_abstraction_on_an_executor_example_uses_the_compiled_kernel():
    namespace = _run("abstraction-on-an-executor")
    assert namespace["abstraction"].kernel == "compiled"
    assert namespace["result"].num_winning > 0


def test_tuning_example_names_tau_and_the_proposed_tau_wins():
    namespace = _run("tuning")
    assert namespace["diagnostics"].binding == "tau"
    assert not namespace["diagnostics"].initial.wins and namespace["effect"].initial_wins
    assert namespace["effect"].winning > namespace["result"].num_winning
    assert "change tau: (0.005) -> (0.03)" in namespace["PRINTED"]
    # The counts the guide quotes beside the example.
    assert namespace["result"].num_winning == 81 and namespace["tube"].num_cells == 671
    assert namespace["effect"].winning == 656


def test_animation_example_records_both_runs():
    namespace = _run("animation")
    replay = namespace["replay"]
    assert replay.labels == ("run 0", "run 1") and replay.frames > 100
    assert replay.path.is_file() and "30 fps" in namespace["PRINTED"]


def test_lqg_example_filter_is_consistent_and_reports_its_band():
    namespace = _run("lqg-pendulum")
    band, result = namespace["band"], namespace["result"]
    assert not result.errors and band.fraction_inside >= 0.7
    assert np.all(namespace["lqg"].kalman.three_sigma([1.0]) > 0)
    assert "mean NEES" in namespace["PRINTED"]


def test_mpc_example_holds_the_bound_and_reaches_the_goal():
    namespace = _run("mpc-pendulum")
    record, log, result = namespace["record"], namespace["log"], namespace["result"]
    u = record.signals["input"].values
    assert np.all(np.abs(u) <= 3.0) and np.max(np.abs(u)) > 3.0 - 1e-3  # the bound binds
    assert result.success_rate == 1.0 and log["failures"] == 0
    assert "failed solves" in namespace["PRINTED"]


def test_file_format_example_refuses_another_plant_and_another_kind():
    namespace = _run("file-format")
    assert "dynamics_sha256" in namespace["PRINTED"] and "not a 'reference'" in \
        namespace["PRINTED"]
    np.testing.assert_array_equal(namespace["K"], [[1.0, 2.0]])


def test_conventions_example_shows_the_typed_errors():
    namespace = _run("conventions")
    assert namespace["options"].solver == "ipopt"
    assert "SolverOptions.solver must be one of" in namespace["PRINTED"]


def test_main_job_list_example_lists_every_study():
    from studies import STUDIES

    printed = _run("main-job-list")["PRINTED"].splitlines()
    assert [line.split()[0] for line in printed] == [name for name, _ in STUDIES]


# -- the pages ----------------------------------------------------------------------------------


def test_readme_is_short_and_keeps_its_generated_block():
    text = README.read_text()
    assert len(text.splitlines()) <= README_MAX_LINES
    assert text.count(README_BEGIN) == 1 and text.count(README_END) == 1
    assert "make studies" in text and "make test" in text


def _anchors(page: Path) -> set[str]:
    """GitHub's anchors of the headings of ``page``."""
    outside_code = FENCE.sub("", page.read_text())
    headings = re.findall(r"^#+ (.+)$", outside_code, re.M)
    return {re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-") for h in headings}


@pytest.mark.parametrize("page", _pages(), ids=_label)
def test_every_relative_link_resolves(page):
    for target in LINK.findall(FENCE.sub("", page.read_text())):
        if re.match(r"\w+://", target):
            continue
        path, _, anchor = target.partition("#")
        linked = (page.parent / path).resolve() if path else page
        assert linked.is_file(), f"{_label(page)}: link {target!r}: no file {linked}"
        if anchor and linked.suffix == ".md":
            assert anchor in _anchors(linked), f"{_label(page)}: link {target!r}: no heading"


@pytest.mark.parametrize("page", [p for p in _pages() if p != GENERATED], ids=_label)
def test_hand_written_prose_quotes_no_measurement(page):
    """Measured figures live in generated output (the run directory, docs/results.md, the
    README's generated block); a page says what is measured and where it is written."""
    text = FENCE.sub("", page.read_text())
    if page == README:
        head, rest = text.split(README_BEGIN, 1)
        text = head + rest.split(README_END, 1)[1]
    quoted = measurements(text)
    assert not quoted, f"{_label(page)} quotes measurements: {quoted}"


# -- the generated pages ------------------------------------------------------------------------


def _study(name: str, rows: list[list], tmp_path: Path) -> StudyResult:
    result = StudyResult(name, f"The {name} study", elapsed_s=1.5)
    result.headline = rows
    result.checks = [Check("reaches the goal", True, "error 1e-6")]
    result.notes = [f"{name} note"]
    return result


def test_update_readme_writes_a_short_headline_and_the_whole_results_page(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{README_BEGIN}\nold\n{README_END}\noutro\n")
    results = [_study("first", [["pendulum", "CPU time s", 2.01, 0.0201, 0.01],
                                ["pendulum", "t_f s", 1.95, 2.46, 1.26]], tmp_path),
               _study("second", [["unicycle", "abstraction s", 132.8, 3.63, 0.0274]], tmp_path),
               _study("third", [], tmp_path)]
    metadata = {**environment_metadata(3), "total_s": 12.0}
    assert update_readme(readme, results, metadata)
    text = readme.read_text()
    assert text.startswith("intro\n") and text.endswith("outro\n") and "old" not in text
    assert "| pendulum | CPU time s | 2.01 | 0.0201 | 0.01 |" in text
    assert "| unicycle | abstraction s | 132.8 | 3.63 | 0.0274 |" in text
    assert "t_f s" not in text  # only each study's lead row
    assert "All 3 values" in text and "(docs/results.md)" in text
    page = (tmp_path / RESULTS_PAGE).read_text()
    assert page.startswith("# Results\n") and "do not edit by hand" in page
    assert "| pendulum | t_f s | 1.95 | 2.46 | 1.26 |" in page
    assert "## The second study" in page and "1/1 checks passed" in page
    assert "- [x] reaches the goal: error 1e-6" in page and "third note" in page


def test_update_readme_writes_nothing_without_a_block(tmp_path):
    plain = tmp_path / "README.md"
    plain.write_text("no block")
    assert not update_readme(plain, [], {**environment_metadata(3), "total_s": 1.0})
    assert not (tmp_path / RESULTS_PAGE).exists() and plain.read_text() == "no block"


def test_the_results_page_is_generated():
    assert GENERATED.read_text().startswith("# Results\n")
    assert "do not edit by hand" in GENERATED.read_text()
    assert not [b for b in _blocks(GENERATED) if b[0] in ("python", "py")]


def test_numeric_route_example_stabilizes_the_arm_and_refuses_the_abstraction():
    namespace = _run("numeric-route")
    arm, stage1 = namespace["arm"], namespace["stage1"]
    assert arm.route == "numeric" and namespace["refused"]
    assert np.linalg.eigvals(stage1.A - stage1.B @ stage1.K).real.max() < 0
    np.testing.assert_allclose(namespace["gravity"], 0.0, atol=1e-9)
    assert "numeric route, n = 8" in namespace["PRINTED"]
