"""The launcher's process management: every child stopped, nothing left behind."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import pytest

from itasc_core.launcher import ChildSpec, ProcessGroup, executable_path, ros_args

# a child that ignores SIGINT and starts a grandchild: the worst case for clean-up
STUBBORN = """
import signal, subprocess, sys, time
signal.signal(signal.SIGINT, signal.SIG_IGN)
g = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
print("grandchild", g.pid, flush=True)
time.sleep(600)
"""

POLITE = """
import signal, sys, time
signal.signal(signal.SIGINT, lambda *a: sys.exit(0))
print("up", flush=True)
time.sleep(600)
"""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie is gone for our purposes
    stat = Path(f"/proc/{pid}/stat")
    return stat.exists() and stat.read_text().split()[2] != "Z"


def _wait_line(child, prefix: str, timeout: float = 10.0) -> str:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for line in child.log_tail(5).splitlines():
            if line.startswith(prefix):
                return line
        time.sleep(0.05)
    raise AssertionError(f"{child.name} never printed {prefix!r}: {child.log_tail()}")


def test_stop_all_leaves_nothing_behind(tmp_path: Path) -> None:
    group = ProcessGroup(tmp_path)
    polite = group.start(ChildSpec("polite", [sys.executable, "-c", POLITE]))
    stubborn = group.start(ChildSpec("stubborn", [sys.executable, "-c", STUBBORN]))
    _wait_line(polite, "up")
    grandchild = int(_wait_line(stubborn, "grandchild").split()[1])
    codes = group.stop_all(grace=1.0)
    assert codes["polite"] == 0  # stopped by SIGINT, cleanly
    assert codes["stubborn"] is not None and codes["stubborn"] != 0  # needed SIGTERM
    for pid in (polite.proc.pid, stubborn.proc.pid, grandchild):
        # SIGKILL is delivered asynchronously: give the kernel a moment to finish the process
        deadline = time.monotonic() + 5.0
        while _alive(pid) and time.monotonic() < deadline:
            time.sleep(0.02)
        assert not _alive(pid), pid


def test_dead_required_child_is_reported_with_its_log(tmp_path: Path) -> None:
    group = ProcessGroup(tmp_path)
    child = group.start(ChildSpec("crash", [sys.executable, "-c", "print('boom: bad config'); raise SystemExit(3)"]))
    child.proc.wait(timeout=10)
    assert group.dead() == [child]
    assert "boom: bad config" in child.log_tail()
    group.stop_all()


def test_ros_args_render_parameter_overrides() -> None:
    args = ros_args([Path("a.yaml")], {"lockstep": True, "rate": 2.5, "xs": [1, 2]})
    assert args == ["--ros-args", "--params-file", "a.yaml", "-p", "lockstep:=true", "-p", "rate:=2.5",
                    "-p", "xs:=[1,2]"]


def test_executables_are_found_beside_the_launchers_python_without_path() -> None:
    # `.venv/bin/itasc-experiment` run without activating the venv: the nodes are still found
    assert Path(executable_path("itasc-record", "")) == Path(sys.executable).parent / "itasc-record"
    with pytest.raises(SystemExit, match="itasc-nonesuch: no such executable"):
        executable_path("itasc-nonesuch", "")


def test_a_second_run_keeps_the_last_runs_bag(tmp_path: Path) -> None:
    from itasc_core.nodes.experiment import keep_previous_bag

    assert keep_previous_bag(tmp_path) is None
    for run in ("first", "second"):
        (tmp_path / "bag").mkdir()
        (tmp_path / "bag" / "metadata.yaml").write_text(run)
        assert keep_previous_bag(tmp_path) == tmp_path / "bag.previous"
        assert not (tmp_path / "bag").exists()
        assert (tmp_path / "bag.previous" / "metadata.yaml").read_text() == run
