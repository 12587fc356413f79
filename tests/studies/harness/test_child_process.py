"""Children of the main job die with it: SIGKILL of the parent (the kernel's parent-death
signal) and an interrupt of the parent (its process group killed), grandchildren included."""

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from studies.harness.child_process import PARENT_GONE_EXIT, run_python

pytestmark = [pytest.mark.timeout(120),
              pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux prctl")]

ROOT = Path(__file__).resolve().parents[3]

SLEEPER = textwrap.dedent("""
    import os, subprocess, sys, time
    grandchild = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"])
    with open(os.environ["PID_FILE"] + ".tmp", "w") as out:
        out.write(f"{os.getpid()} {grandchild.pid}")
    os.replace(os.environ["PID_FILE"] + ".tmp", os.environ["PID_FILE"])
    time.sleep(120)
""")

PARENT = textwrap.dedent("""
    import signal, sys
    signal.signal(signal.SIGINT, signal.default_int_handler)
    import studies.harness.abcd_case_run as case_run
    case_run.CHILD_MODULE = "sleeper"  # the case child's own launch line, a sleeping child
    case_run.run_case_in_subprocess("a_case", True, __import__("pathlib").Path(sys.argv[1]))
""")


def _alive(pid: int) -> bool:
    """Running (a zombie waiting for a reaper counts as dead)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")


def _start_parent(tmp_path):
    (tmp_path / "sleeper.py").write_text(SLEEPER)
    pid_file = tmp_path / "pids"
    env = {**os.environ, "PID_FILE": str(pid_file),
           "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)])}
    parent = subprocess.Popen([sys.executable, "-c", PARENT, str(tmp_path / "work")], env=env,
                              cwd=ROOT, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not pid_file.exists():
        assert parent.poll() is None, parent.stderr.read()
        assert time.monotonic() < deadline, "the child never started"
        time.sleep(0.05)
    child, grandchild = (int(p) for p in pid_file.read_text().split())
    return parent, child, grandchild


def _wait_dead(pids, seconds=10.0) -> list[int]:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and any(_alive(p) for p in pids):
        time.sleep(0.05)
    return [p for p in pids if _alive(p)]


def _cleanup(pids):
    for pid in pids:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def test_the_case_child_dies_when_the_main_job_is_killed(tmp_path):
    parent, child, grandchild = _start_parent(tmp_path)
    try:
        parent.kill()  # SIGKILL: no exit path of the parent runs
        parent.communicate(timeout=30)  # reaps it and closes its pipes
        assert _wait_dead([child]) == []  # the kernel's parent-death signal
    finally:
        _cleanup([child, grandchild])


def test_an_interrupted_main_job_kills_the_childs_whole_group(tmp_path):
    parent, child, grandchild = _start_parent(tmp_path)
    try:
        parent.send_signal(signal.SIGINT)  # KeyboardInterrupt inside run_python
        _, err = parent.communicate(timeout=30)
        assert "KeyboardInterrupt" in err
        assert _wait_dead([child, grandchild]) == []
    finally:
        _cleanup([child, grandchild])


def test_run_python_returns_the_childs_output_and_status():
    done = run_python(["-c", "import sys; print(sys.argv[1:]); sys.exit(3)", "a", "b"])
    assert done.returncode == 3 and done.stdout == "['a', 'b']\n"
    done = run_python(["-m", "json.tool", "--help"])
    assert done.returncode == 0 and "json.tool" in done.stdout
    with pytest.raises(ValueError, match="must start with '-m MODULE' or '-c CODE'"):
        run_python(["script.py"])


def test_a_child_whose_parent_is_gone_does_not_run():
    code = ("import os, sys; from studies.harness.child_process import die_with_parent; "
            "die_with_parent(os.getppid() + 1); print('ran')")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT)
    assert done.returncode == PARENT_GONE_EXIT and done.stdout == ""
    done = subprocess.run([sys.executable, "-c", code.replace(" + 1", "")], capture_output=True,
                          text=True, cwd=ROOT)
    assert done.returncode == 0 and done.stdout == "ran\n"  # its own parent: it runs


FORKING_PARENT = textwrap.dedent("""
    import os, sys
    import studies.harness.abcd_case_run  # registers the case child: the server preloads Drake
    from studies.harness.child_process import run_python
    for arguments, env in ((["5"], None), (["5"], dict(os.environ)), (["fail"], None),
                           (["message"], None)):
        done = run_python(["-m", "probe_child", *arguments], env=env)
        print(repr((done.returncode, done.stdout, done.stderr.strip().splitlines()[-1:])))
""")


def test_a_module_child_is_forked_from_the_preloaded_server_and_reports_as_a_new_one(
        tmp_path):
    (tmp_path / "probe_child.py").write_text(textwrap.dedent("""
        import sys
        print("drake preloaded:", "pydrake" in sys.modules, sys.argv[1:], flush=True)
        if sys.argv[1] == "fail":
            raise ZeroDivisionError("the child divided by zero")
        if sys.argv[1] == "message":
            sys.exit("a message instead of a status")
        sys.exit(int(sys.argv[1]))
    """))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)])}
    done = subprocess.run([sys.executable, "-c", FORKING_PARENT], env=env, cwd=ROOT,
                          capture_output=True, text=True, timeout=100)
    assert done.returncode == 0, done.stderr
    forked, fresh, failed, message = (eval(line) for line in done.stdout.splitlines())
    assert forked == (5, "drake preloaded: True ['5']\n", [])  # no new interpreter
    assert fresh == (5, "drake preloaded: False ['5']\n", [])  # env given: a new one
    assert failed[0] == 1 and failed[2] == ["ZeroDivisionError: the child divided by zero"]
    assert message[0] == 1 and message[2] == ["a message instead of a status"]
