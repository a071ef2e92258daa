"""itasc_core.nodes.shell: ROS argument splitting, throttled logs, the contract's QoS and run()."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from itasc_core.nodes.shell import CLOCK_RESTART, Throttle, clock_restarted, qos, split_ros_args, stamp_fault


# --- split_ros_args -----------------------------------------------------------------------------------------
def test_split_without_ros_args_keeps_everything_own():
    assert split_ros_args(["--duration", "5", "-h"]) == (["--duration", "5", "-h"], [])
    assert split_ros_args([]) == ([], [])


def test_split_ros_args_run_to_the_end_without_a_double_dash():
    assert split_ros_args(["--duration", "5", "--ros-args", "--params-file", "f.yaml", "-p", "a:=1"]) == (
        ["--duration", "5"], ["--params-file", "f.yaml", "-p", "a:=1"])


def test_split_a_double_dash_ends_the_ros_arguments():
    own, ros = split_ros_args(["--duration", "5", "--ros-args", "--params-file", "f.yaml", "-p", "a:=1", "--", "-h"])
    assert own == ["--duration", "5", "-h"] and ros == ["--params-file", "f.yaml", "-p", "a:=1"]


def test_split_a_double_dash_outside_the_ros_arguments_is_the_programs():
    assert split_ros_args(["--", "x", "--ros-args", "-p", "a:=1"]) == (["--", "x"], ["-p", "a:=1"])
    # only the first -- after --ros-args ends them
    assert split_ros_args(["--ros-args", "-p", "a:=1", "--", "--"]) == (["--"], ["-p", "a:=1"])


def test_split_ros_args_twice_joins_the_sections():
    own, ros = split_ros_args(["a", "--ros-args", "-p", "x:=1", "--", "b", "--ros-args", "-r", "c:=d", "--", "e"])
    assert own == ["a", "b", "e"] and ros == ["-p", "x:=1", "-r", "c:=d"]
    assert split_ros_args(["--ros-args", "-p", "x:=1", "--ros-args", "-p", "y:=2"]) == ([], ["-p", "x:=1", "-p",
                                                                                            "y:=2"])


def test_cli_re_exports_split_ros_args():
    from itasc_core import cli

    assert cli.split_ros_args is split_ros_args


# --- stamp_fault --------------------------------------------------------------------------------------------
def test_stamp_fault_names_ahead_duplicate_and_older_stamps():
    assert stamp_fault(10.0, 9.9, 10.0, 0.5) is None
    assert stamp_fault(10.6, 9.9, 10.0, 0.5)[0] == "stamp_ahead"
    assert stamp_fault(float("nan"), None, 10.0, 0.5)[0] == "stamp_ahead"
    assert stamp_fault(99.0, None, 0.0, 0.5) is None  # a sim clock before its first /clock: not checked
    assert stamp_fault(9.9, 9.9, 10.0, 0.5)[0] == "stamp_duplicate"
    assert stamp_fault(9.5, 9.9, 10.0, 0.5)[0] == "stamp_old"
    assert stamp_fault(2.0, 9.9, 10.0, 0.5) is None  # more than a second back: a restarted clock
    assert stamp_fault(2.0, 9.9, 10.0, 0.5, restarts=False)[0] == "stamp_old"  # unless restarts are refused



def test_a_restart_is_the_stamp_and_the_clock_gone_back_not_one_stale_message():
    assert clock_restarted(0.004, 6.6, 0.0)  # a sim started again: its first /clock (0) and joint state
    assert clock_restarted(0.2, 6.6, 0.1)
    assert not clock_restarted(0.2, 6.6, 6.604)  # one stale message: the clock is where it was
    assert not clock_restarted(0.2, 6.6, 10.0)  # nor a clock that went on (a bag replayed without its clock)
    assert not clock_restarted(6.6 - CLOCK_RESTART + 0.01, 6.6, 0.0)  # back by less: stamp_old, not a restart
    assert not clock_restarted(0.004, None, 0.0)  # nothing taken yet
    assert not clock_restarted(float("nan"), 6.6, 0.0)


@pytest.mark.ros
def test_throttle_warns_and_errors_on_one_rclpy_logger():
    """rclpy fixes a call site's severity: a warning and then an error through one Throttle must both log."""
    from rclpy.logging import get_logger

    th = Throttle(get_logger("throttle_test"))
    assert th.warn("a", "a warning") and th.error("b", "an error")


# --- Throttle -----------------------------------------------------------------------------------------------
class FakeLogger:
    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def warning(self, text: str) -> None:
        self.lines.append(("warning", text))

    def error(self, text: str) -> None:
        self.lines.append(("error", text))


def test_throttle_logs_once_per_period_per_key_and_counts_every_call():
    log, now = FakeLogger(), [100.0]  # wall seconds
    th = Throttle(log, clock=lambda: now[0])
    assert th.period == 1.0
    assert th.warn("scan", "bad scan 1") is True
    assert th.warn("scan", "bad scan 2") is False
    assert th.warn("seed", "bad seed") is True  # another key has its own period
    now[0] += 0.99
    assert th.warn("scan", "bad scan 3") is False
    now[0] += 0.01
    assert th.warn("scan", "bad scan 4") is True
    assert log.lines == [("warning", "bad scan 1"), ("warning", "bad seed"), ("warning", "bad scan 4")]
    assert th.counts == {"scan": 4, "seed": 1}
    assert th.diagnostics() == {"warnings.scan": "4", "warnings.seed": "1"}
    assert th.diagnostics("errors.") == {"errors.scan": "4", "errors.seed": "1"}


def test_throttle_levels_and_a_period_per_call():
    log, now = FakeLogger(), [100.0]
    th = Throttle(log, period=2.0, clock=lambda: now[0])
    th.error("image", "no image")
    th.warn("ready", "ready")
    now[0] += 2.5
    assert th.error("image", "no image again") is True
    assert th.warn("ref", "bad ref", period=5.0) is True
    now[0] += 4.0
    assert th.warn("ref", "bad ref", period=5.0) is False
    assert log.lines == [("error", "no image"), ("warning", "ready"), ("error", "no image again"),
                         ("warning", "bad ref")]
    assert th.counts == {"image": 2, "ready": 1, "ref": 2}


def test_throttle_runs_on_the_wall_clock_by_default():
    th = Throttle(FakeLogger())
    assert th.clock is time.monotonic


# --- qos ----------------------------------------------------------------------------------------------------
def test_settle_heap_freezes_what_lives_and_frees_it_when_called_again():
    """A node's start-up objects leave the collector's passes; a rebuild (the solver's task reset) settles
    again, and the old objects, cycles included, are collected then."""
    import gc
    import weakref

    from itasc_core.nodes.shell import settle_heap

    class Node:  # a start-up object that refers to itself, as a task's parts do
        def __init__(self) -> None:
            self.me = self

    try:
        old = Node()
        alive = weakref.ref(old)
        settle_heap()
        assert gc.get_freeze_count() > 0
        del old
        gc.collect()
        assert alive() is not None  # frozen: the full pass does not walk it
        settle_heap()
        assert alive() is None
    finally:
        gc.unfreeze()


def test_qos_kinds_are_the_contracts():
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy

    want = {
        "sensor": (ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE, 5),
        "reliable": (ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE, 10),
        "latched": (ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL, 1),
        "sensor_queue": (ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE, 100),
    }
    for kind, (reliability, durability, depth) in want.items():
        p = qos(kind)
        assert (p.reliability, p.durability, p.depth, p.history) == (
            reliability, durability, depth, HistoryPolicy.KEEP_LAST), kind
    assert qos("sensor", depth=1).depth == 1 and qos("reliable", 100).depth == 100
    with pytest.raises(ValueError, match="unknown QoS kind"):
        qos("fast")


def test_overridable_lists_the_four_policies():
    from rclpy.qos import QoSPolicyKind

    from itasc_core.nodes import shell as node_shell

    assert set(node_shell.OVERRIDABLE.policy_kinds) == {
        QoSPolicyKind.RELIABILITY, QoSPolicyKind.DURABILITY, QoSPolicyKind.HISTORY, QoSPolicyKind.DEPTH}
    with pytest.raises(AttributeError):
        node_shell.NOT_THERE  # noqa: B018


def test_importing_the_module_does_not_import_rclpy():
    code = "import sys, itasc_core.nodes.shell; print('rclpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == "False", out.stderr


# --- run ----------------------------------------------------------------------------------------------------
NODE_SCRIPT = textwrap.dedent("""
    import argparse, sys, threading
    from itasc_core.nodes.shell import run

    def make_node():
        from rclpy.node import Node

        mode = sys.argv[1]
        if mode == "config_error":
            raise SystemExit("shell_test: fix the parameter x (got -1)")

        class ShellTest(Node):
            def __init__(self):
                super().__init__("shell_test")
                if mode == "done":
                    self.done = threading.Event()
                    self.create_timer(0.2, self.done.set)
                self.create_timer(0.05, self._ready)
                self._said = False

            def _ready(self):
                if not self._said:
                    print("ready", flush=True)
                    self._said = True

            def shutdown(self):
                print(f"shutdown context_ok={self.context.ok()}", flush=True)
                return 3 if mode == "done" else None

        return ShellTest()

    parser = argparse.ArgumentParser(prog="shell_test")
    parser.add_argument("mode")
    sys.exit(run(make_node, sys.argv[1:], parser))
""")


def _run_script(args: list[str], ros_env: dict[str, str], timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", NODE_SCRIPT, *args], env=ros_env, capture_output=True, text=True,
                          timeout=timeout)


def test_run_a_config_error_exits_non_zero_with_the_message_and_no_traceback(ros_env):
    out = _run_script(["config_error", "--ros-args", "-p", "x:=-1"], ros_env)
    assert out.returncode == 2, out.stderr
    assert "shell_test: fix the parameter x (got -1)" in out.stderr
    assert "Traceback" not in out.stderr


def test_run_a_bad_own_option_exits_2_before_ros(ros_env):
    out = _run_script(["config_error", "--frobnicate"], ros_env)
    assert out.returncode == 2 and "unrecognized arguments: --frobnicate" in out.stderr
    out = _run_script(["--help"], ros_env)
    assert out.returncode == 0 and "usage: shell_test" in out.stdout


def test_run_a_node_that_ends_its_own_run_returns_its_shutdown_status(ros_env):
    out = _run_script(["done"], ros_env)
    assert out.returncode == 3, out.stderr
    assert "shutdown context_ok=True" in out.stdout


@pytest.mark.parametrize("stop_signal", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_run_exits_0_on_a_stop_signal_with_ros_still_up_in_shutdown(ros_env, stop_signal):
    proc = subprocess.Popen([sys.executable, "-c", NODE_SCRIPT, "spin"], env=ros_env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()  # blocks until the node spins (or the process ends)
        assert line.strip() == "ready", proc.stderr.read() if proc.stderr else ""
        os.killpg(proc.pid, stop_signal)
        stdout, stderr = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 0, stderr
    assert "shutdown context_ok=True" in stdout  # shutdown() ran, and could still publish the last messages
    assert "Traceback" not in stderr, stderr
