"""The main job: results only under --out, a fresh run directory per run, bad options exit 2.

The whole job runs once in --quick mode; the other tests swap the registry for
tiny fake studies (a module written to tmp_path) so each runs in milliseconds.
"""

import functools
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import studies.__main__ as main_job
import studies.harness.environment
from studies import STUDIES
from studies.__main__ import INTERRUPTED_EXIT, README, TERMINATED_EXIT, main
from studies.harness.files import WRITE_FAILED_EXIT
from studies.harness.report import README_BEGIN, README_END
from studies.harness.run_directory import LATEST, MARKER
from systems.executors import ExecutorOptions

TIMING_COLUMNS = ("wall [s]", "per run [ms]", "stage-2 Riccati [s]", "goal [s]",
                  "funnel [s]")  # differ from run to run

FAKE_STUDIES = textwrap.dedent('''
    import os
    import shutil
    import signal
    import time

    from studies.harness.results import StudyResult

    TITLE = "a fake study"
    EXECUTORS = []  # what each study was given, for the tests


    def _result(config, name):
        EXECUTORS.append(config.executor)
        directory = config.study_dir(name)
        (directory / "data.txt").write_text(f"seed {config.seed}")
        result = StudyResult(name, TITLE, summary="A fake study: one check, one headline.")
        if os.environ.get("FAKE_STUDY_FIGURE_BYTES"):  # embedded in report.html as base64
            figure = directory / "figure.png"
            figure.write_bytes(b"x" * int(os.environ["FAKE_STUDY_FIGURE_BYTES"]))
            result.figures.append((figure, "a figure"))
        result.check("ran", True)
        result.compare("fake experiment", "answer", 42.0, 42.0)
        return result


    def first(config):
        if os.environ.get("FAKE_STUDY_DELETE_RUN"):
            shutil.rmtree(config.out_dir)
        return _result(config, "first")


    def second(config):
        if os.environ.get("FAKE_STUDY_INTERRUPT"):
            raise KeyboardInterrupt
        if os.environ.get("FAKE_STUDY_SIGTERM"):
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(30)
        if os.environ.get("FAKE_STUDY_RAISE"):
            raise ZeroDivisionError("the second study divided by zero")
        return _result(config, "second")
''')


@pytest.fixture
def fake_registry(tmp_path, monkeypatch):
    """STUDIES = [("first", ...), ("second", ...)], two tiny studies; returns the --out path."""
    package = tmp_path / "fake_package"
    package.mkdir()
    (package / "fake_studies.py").write_text(FAKE_STUDIES)
    for name in ("first", "second"):
        (package / f"fake_{name}.py").write_text(
            f"from fake_studies import TITLE, {name} as run  # noqa: F401\n")
    monkeypatch.syspath_prepend(str(package))
    for module in ("fake_studies", "fake_first", "fake_second"):
        monkeypatch.delitem(sys.modules, module, raising=False)
    monkeypatch.setattr(main_job, "STUDIES", [("first", "fake_first"), ("second", "fake_second")])
    return tmp_path / "results"


def _runs(out):
    return sorted(p for p in out.iterdir() if p.name.startswith("run-"))


E2E_STUDIES = ("chapter2", "chapter3", "bench_plants")
"""Real studies the end-to-end run holds: a chapter, one with replays, a benchmark. Every study's
own quick run (its checks, tables, figures and replays) is tested beside its package."""


@pytest.mark.slow
def test_quick_main_job_writes_a_complete_run_and_leaves_readme_alone(tmp_path, capsys):
    readme_before = README.read_text()
    assert main(["--quick", "--no-progress", "--seed", "7", "--out", str(tmp_path),
                 "--only", ",".join(E2E_STUDIES)]) == 0
    run_dir = (tmp_path / LATEST).resolve()
    assert run_dir.parent == tmp_path.resolve() and not (run_dir / MARKER).exists()
    run = json.loads((run_dir / "run.json").read_text())
    assert [s["name"] for s in run["studies"]] == list(E2E_STUDIES)
    assert all(s["passed"] for s in run["studies"])
    assert run["metadata"]["seed"] == 7 and run["metadata"]["mode"] == "quick"
    assert run["metadata"]["complete"] is True
    markdown = (run_dir / "report.md").read_text()
    assert "The paper beside ours" in markdown and "versions: python" in markdown
    assert "data:image/png;base64," in (run_dir / "report.html").read_text()
    for name in E2E_STUDIES:
        assert (run_dir / name / "summary.json").exists()
    assert README.read_text() == readme_before
    out = capsys.readouterr().out
    assert "report:" in out
    summary = [line for line in out.splitlines() if line.split(" ", 1)[0] in dict(STUDIES)]
    assert [line.split()[:2] for line in summary] == [[name, "passed"] for name in E2E_STUDIES]
    records = json.loads((run_dir / "chapter3" / "summary.json").read_text())["animations"]
    assert len(records) == 3 and all(r["frames"] > 1 for r in records)
    for record in records:  # the report links each replay
        path = Path(record["path"])
        assert path.parent == run_dir / "chapter3" and path.stat().st_size > 1_000_000
        assert f"(chapter3/{path.name})" in markdown


def test_each_run_gets_a_fresh_directory_and_latest_follows(fake_registry):
    assert main(["--no-progress", "--seed", "1", "--out", str(fake_registry)]) == 0
    assert main(["--no-progress", "--seed", "2", "--out", str(fake_registry)]) == 0
    first, second = _runs(fake_registry)
    assert (fake_registry / LATEST).resolve() == second.resolve()
    assert (first / "first" / "data.txt").read_text() == "seed 1"  # untouched
    assert json.loads((first / "run.json").read_text())["metadata"]["seed"] == 1
    assert (second / "second" / "data.txt").read_text() == "seed 2"


def test_an_interrupted_rerun_is_marked_and_leaves_the_previous_run_alone(fake_registry,
                                                                           monkeypatch, capsys):
    assert main(["--no-progress", "--seed", "1", "--out", str(fake_registry)]) == 0
    monkeypatch.setenv("FAKE_STUDY_INTERRUPT", "1")
    assert main(["--no-progress", "--seed", "7", "--out", str(fake_registry)]) == \
        INTERRUPTED_EXIT
    complete, partial = _runs(fake_registry)
    assert (fake_registry / LATEST).resolve() == complete.resolve()
    assert json.loads((complete / "run.json").read_text())["metadata"]["seed"] == 1
    assert (complete / "second" / "data.txt").read_text() == "seed 1"
    marker = json.loads((partial / MARKER).read_text())
    assert marker["seed"] == 7 and "not run: second" in marker["state"]
    run = json.loads((partial / "run.json").read_text())
    assert run["metadata"]["complete"] is False and run["metadata"]["not_run"] == ["second"]
    assert "INCOMPLETE run (interrupted): not run: second" in (partial / "report.md").read_text()
    assert not (partial / "second").exists()  # nothing of another run beside this report
    assert "marked INCOMPLETE" in capsys.readouterr().err


def test_a_study_that_raises_fails_the_run_but_the_others_run(fake_registry, monkeypatch,
                                                               capsys):
    monkeypatch.setenv("FAKE_STUDY_RAISE", "1")
    assert main(["--no-progress", "--out", str(fake_registry)]) == 1
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[:2] for line in lines[:2]] == [["first", "passed"], ["second", "FAILED"]]
    assert lines[0].split("checks ")[1].startswith("1/1") and "first failed" not in lines[0]
    assert "checks 0/1" in lines[1] and \
        lines[1].endswith("first failed: ran to the end without an exception")
    run_dir = (fake_registry / LATEST).resolve()
    run = json.loads((run_dir / "run.json").read_text())
    assert [(s["name"], s["passed"]) for s in run["studies"]] == [("first", True),
                                                                  ("second", False)]
    assert "ZeroDivisionError: the second study divided by zero" in \
        (run_dir / "report.md").read_text()


def test_readme_is_rewritten_only_with_the_flag(fake_registry, tmp_path, monkeypatch):
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{README_BEGIN}\nold\n{README_END}\n")
    monkeypatch.setattr(main_job, "README", readme)
    assert main(["--no-progress", "--out", str(fake_registry)]) == 0
    assert "old" in readme.read_text()
    assert main(["--no-progress", "--update-readme", "--out", str(fake_registry)]) == 0
    assert "old" not in readme.read_text() and "| fake experiment | answer |" in readme.read_text()


def _exit_status(argv, capsys) -> tuple[int, str]:
    with pytest.raises(SystemExit) as info:
        main(argv)
    return info.value.code, capsys.readouterr().err


@pytest.mark.parametrize("only", [",", "", " , ", "chapter2,,chapter3"])
def test_an_empty_or_malformed_only_is_an_error(only, tmp_path, capsys):
    code, err = _exit_status(["--only", only, "--out", str(tmp_path)], capsys)
    assert code == 2 and "is malformed" in err
    assert not list(tmp_path.iterdir())  # nothing ran


@pytest.mark.parametrize("seed", ["-1", "1.5", "x", str(2**63)])
def test_a_bad_seed_is_an_error(seed, tmp_path, capsys):
    code, err = _exit_status(["--seed", seed, "--out", str(tmp_path)], capsys)
    assert code == 2 and "--seed" in err


def test_an_out_that_cannot_hold_a_run_is_an_error(tmp_path, capsys):
    afile = tmp_path / "a_file"
    afile.write_text("")
    cases = [(afile, "is a file, not a directory"), (afile / "below", "which is a file")]
    if (sys.platform.startswith("linux")):
        cases.append(("/sys/drake_results_probe", "cannot write to --out"))
    for out, message in cases:
        code, err = _exit_status(["--out", str(out)], capsys)
        assert code == 2 and message in err


def test_update_readme_needs_a_full_run_of_everything(tmp_path, capsys):
    for extra in (["--quick"], ["--only", "chapter2"]):
        code, err = _exit_status(["--update-readme", "--out", str(tmp_path)] + extra, capsys)
        assert code == 2 and "--update-readme needs a full run" in err


@pytest.mark.slow
def test_quick_chapter3_on_a_local_cluster_gives_the_local_runs_tables(tmp_path):
    """Every Monte-Carlo batch of the study (and its region-of-attraction bisection) runs on
    the cluster; same seed, same tables, but for the timings."""
    tables = {}
    for executor in ("local", "dask"):
        out = tmp_path / executor
        assert main(["--quick", "--no-progress", "--only", "chapter3", "--executor", executor,
                     "--out", str(out)]) == 0
        run = json.loads((out / LATEST / "run.json").read_text())
        summary = json.loads((out / LATEST / "chapter3" / "summary.json").read_text())
        assert run["metadata"]["executor"] == summary["executor"]
        tables[summary["executor"]] = [
            [{k: v for k, v in row.items() if k not in TIMING_COLUMNS}
             for row in table["records"]] for table in summary["tables"]]
    assert set(tables) == {"local", "dask LocalCluster (2 workers x 1 thread)"}
    local, dask = tables.values()
    assert sum(len(rows) for rows in local) > 10 and local == dask


@pytest.mark.slow
def test_executor_dask_gives_every_study_one_cluster_closed_at_the_end(fake_registry):
    assert main(["--no-progress", "--executor", "dask", "--out", str(fake_registry)]) == 0
    seen = sys.modules["fake_studies"].EXECUTORS
    assert len(seen) == 2 and seen[0] is seen[1] and type(seen[0]).__name__ == "DaskExecutor"
    assert seen[0].client.status == "closed"
    run = json.loads(((fake_registry / LATEST) / "run.json").read_text())
    assert run["metadata"]["executor"].startswith("dask LocalCluster")


@pytest.mark.parametrize("flags, message", [
    (["--executor", "local", "--scheduler", "tcp://host:8786"], "needs kind 'dask'"),
    (["--scheduler", "tcp:// host"], "is not a scheduler address"),
    (["--executor", "spark"], "invalid choice"),
])
def test_bad_executor_flags_are_an_error(flags, message, tmp_path, capsys):
    code, err = _exit_status(flags + ["--out", str(tmp_path)], capsys)
    assert code == 2 and message in err
    assert not list(tmp_path.iterdir())  # nothing ran


@pytest.mark.slow
def test_a_scheduler_that_does_not_answer_exits_2_before_anything_runs(fake_registry,
                                                                       monkeypatch, capsys):
    monkeypatch.setattr(studies.harness.environment, "ExecutorOptions",
                        functools.partial(ExecutorOptions, connect_timeout_s=1.0))
    code = main(["--no-progress", "--scheduler", "tcp://127.0.0.1:9",
                 "--out", str(fake_registry)])
    assert code == 2 and "no Dask scheduler answered at" in capsys.readouterr().err
    assert not fake_registry.exists() or not _runs(fake_registry)


@pytest.mark.parametrize("address, message", [
    ("inproc://nothing", "its scheme 'inproc' is not one of a remote scheduler's"),
    ("tcp://", "needs a host and a port"),
])
def test_a_scheduler_address_of_no_remote_scheduler_exits_2(address, message, tmp_path,
                                                             capsys):
    code, err = _exit_status(["--scheduler", address, "--out", str(tmp_path)], capsys)
    assert code == 2 and message in err and "Traceback" not in err
    assert not list(tmp_path.iterdir())


def test_a_tls_scheduler_that_does_not_answer_exits_2_in_one_line(fake_registry, capsys):
    code = main(["--no-progress", "--scheduler", "tls://127.0.0.1:1",
                 "--out", str(fake_registry)])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("error: no Dask scheduler answered at") and \
        err.count("\n") == 1
    assert not fake_registry.exists() or not _runs(fake_registry)


ROOT = Path(__file__).resolve().parents[2]
DRIVER = textwrap.dedent("""
    import os, resource, signal, sys
    package, out = sys.argv[1], sys.argv[2]
    sys.path.insert(0, package)
    import studies.__main__ as main_job
    main_job.STUDIES = [("first", "fake_first"), ("second", "fake_second")]
    if os.environ.get("DRIVER_FILE_SIZE_LIMIT"):  # RLIMIT_FSIZE: a write past it fails (EFBIG)
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        limit = int(os.environ["DRIVER_FILE_SIZE_LIMIT"])
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    if os.environ.get("DRIVER_SIGNAL_IN"):  # e.g. "write_html:SIGINT": a signal in that step
        step, name = os.environ["DRIVER_SIGNAL_IN"].split(":")
        real = getattr(main_job, step)
        def interrupted_step(*args, **kwargs):
            os.kill(os.getpid(), getattr(signal, name))
            return real(*args, **kwargs)
        setattr(main_job, step, interrupted_step)
    sys.exit(main_job.main(["--no-progress", "--out", out]))
""")


def _drive(out: Path, **environment) -> subprocess.CompletedProcess:
    """The main job on the fake registry in a child process (signals, resource limits)."""
    driver = out.parent / "driver.py"
    driver.write_text(DRIVER)
    env = {**os.environ, "PYTHONPATH": str(ROOT), **environment}
    return subprocess.run([sys.executable, str(driver), str(out.parent / "fake_package"),
                           str(out)], capture_output=True, text=True, env=env, cwd=ROOT,
                          timeout=300)


def _leftovers(run_dir: Path) -> list[str]:
    return [p.name for p in run_dir.rglob("*.tmp")]


def test_a_report_past_the_file_size_limit_fails_in_one_line_with_its_own_status(
        fake_registry):
    limit = 200_000
    done = _drive(fake_registry, DRIVER_FILE_SIZE_LIMIT=str(limit),
                  FAKE_STUDY_FIGURE_BYTES=str(limit * 3 // 4))  # base64: past the limit
    assert done.returncode == WRITE_FAILED_EXIT == 3, done.stderr
    error = [line for line in done.stderr.splitlines() if line.startswith("error:")]
    assert len(error) == 1 and "Traceback" not in done.stderr
    (run_dir,) = _runs(fake_registry)
    assert f"could not write the results: {run_dir / 'report.html'}: File too large" in error[0]
    assert not (run_dir / "report.html").exists() and not (run_dir / "run.json").exists()
    assert _leftovers(run_dir) == []
    marker = json.loads((run_dir / MARKER).read_text())
    assert marker["state"].startswith("failed: could not write the results") and \
        "report.html" in marker["state"]
    assert not (fake_registry / LATEST).exists()


def test_a_summary_past_the_file_size_limit_leaves_no_truncated_file(fake_registry):
    done = _drive(fake_registry, DRIVER_FILE_SIZE_LIMIT="700")  # summary.json is larger
    assert done.returncode == 3 and "Traceback" not in done.stderr, done.stderr
    (run_dir,) = _runs(fake_registry)
    assert "summary.json: File too large" in done.stderr
    assert not (run_dir / "first" / "summary.json").exists() and _leftovers(run_dir) == []
    assert "failed: could not write the results" in (run_dir / MARKER).read_text()


@pytest.mark.parametrize("step, signal_name, status", [
    ("write_html", "SIGINT", INTERRUPTED_EXIT), ("write_markdown", "SIGTERM", TERMINATED_EXIT),
    ("mark_complete", "SIGINT", INTERRUPTED_EXIT)])
def test_an_interrupt_during_the_final_steps_completes_them_first(fake_registry, step,
                                                                  signal_name, status):
    done = _drive(fake_registry, DRIVER_SIGNAL_IN=f"{step}:{signal_name}")
    assert done.returncode == status, done.stderr
    (run_dir,) = _runs(fake_registry)
    assert "is complete" in done.stderr and "Traceback" not in done.stderr
    assert json.loads((run_dir / "run.json").read_text())["metadata"]["complete"] is True
    assert (run_dir / "report.html").exists() and not (run_dir / MARKER).exists()
    assert (fake_registry / LATEST).resolve() == run_dir.resolve()


def test_a_second_interrupt_while_the_first_is_handled_keeps_the_partial_run_consistent(
        fake_registry):
    done = _drive(fake_registry, FAKE_STUDY_INTERRUPT="1", DRIVER_SIGNAL_IN="write_html:SIGINT")
    assert done.returncode == INTERRUPTED_EXIT and "Traceback" not in done.stderr, done.stderr
    (run_dir,) = _runs(fake_registry)
    assert json.loads((run_dir / "run.json").read_text())["metadata"]["complete"] is False
    assert (run_dir / "report.html").exists()
    assert "not run: second" in json.loads((run_dir / MARKER).read_text())["state"]
    assert not (fake_registry / LATEST).exists()


def test_sigterm_is_handled_like_ctrl_c_with_status_143(fake_registry):
    done = _drive(fake_registry, FAKE_STUDY_SIGTERM="1")
    assert done.returncode == TERMINATED_EXIT == 143, done.stderr
    assert "interrupted by SIGTERM: 1 of 2 studies finished" in done.stderr
    (run_dir,) = _runs(fake_registry)
    state = json.loads((run_dir / MARKER).read_text())["state"]
    assert state == "interrupted by SIGTERM; not run: second"
    assert json.loads((run_dir / "run.json").read_text())["metadata"]["not_run"] == ["second"]
    assert (run_dir / "report.html").exists() and not (fake_registry / LATEST).exists()


def test_a_run_directory_deleted_mid_run_is_not_published(fake_registry, monkeypatch, capsys):
    assert main(["--no-progress", "--out", str(fake_registry)]) == 0
    (earlier,) = _runs(fake_registry)
    capsys.readouterr()
    monkeypatch.setenv("FAKE_STUDY_DELETE_RUN", "1")
    assert main(["--no-progress", "--out", str(fake_registry)]) == WRITE_FAILED_EXIT
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "was removed or replaced during the run" in err
    assert (fake_registry / LATEST).resolve() == earlier.resolve()
    recreated = [run for run in _runs(fake_registry) if run != earlier]
    for run_dir in recreated:  # the study's own writes made it again: marked, not reported
        assert "failed:" in (run_dir / MARKER).read_text()
        assert not (run_dir / "report.md").exists() and not (run_dir / "run.json").exists()
