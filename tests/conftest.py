"""Shared fixtures: an isolated DDS domain per test session and real node
processes that are always cleaned up, even when a test fails.

Node-graph tests: each pytest process gets
its own ``ROS_DOMAIN_ID`` and localhost-only discovery, so concurrent test
runs on the same machine never hear each other. Child nodes are started in
their own process group and killed as a group at teardown.

Under pytest-xdist (``make test`` runs two workers, a whole file each) every
worker has its own pair of domains, and a file marked ``exclusive`` (its
figures depend on wall time: restarts within a sim-time window, replay
timing, real-time sims) runs with the machine to itself: the other workers
wait between their files while it runs, and it waits for the files they are
running to finish.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterable, Iterator
from pathlib import Path

import pytest

pytest_plugins = ["pytester"]  # tests/test_harness.py runs small pytest sessions

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config"
# data kept outside the repository (a real scanner's recording): ITASC_SHARED_DIR, else the folder CI
# provides beside the checkout; the tests that need it skip without it
SHARED = Path(os.environ.get("ITASC_SHARED_DIR", ROOT.parent / "shared"))
LEG_TRACKER_DEMO = SHARED / "data" / "leg_tracker_demo" / "stationary_simple_environment.mcap"
VENV_BIN = Path(sys.executable).parent


def _domain_id() -> int:
    """This process's domain: 10..98, inside the range Fast DDS maps to fixed ports on Linux and away from 0
    (the default). An xdist worker ``gwK`` of ``n`` takes ``base + 2K``, ``base`` shared by the run (from
    ``ITASC_TEST_DOMAIN_ID`` or the controller's pid), so its tests may use that domain and the next one."""
    worker = os.environ.get("PYTEST_XDIST_WORKER")
    given = os.environ.get("ITASC_TEST_DOMAIN_ID")
    if worker is None:
        return int(given) if given else 10 + os.getpid() % 89
    n = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    base = int(given) if given else 10 + (os.getppid() % max(1, 88 // (2 * n))) * 2 * n
    return base + 2 * int(worker.removeprefix("gw"))


# Set before anything imports rclpy, so in-process test nodes join the same isolated domain.
os.environ["ROS_DOMAIN_ID"] = str(_domain_id())
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
os.environ.setdefault("ITASC_CONFIG_DIR", str(CONFIG))
# ROS's own state (logs, the solver's kept F/T bias) in this test run's own folder, not the user's ~/.ros
os.environ.setdefault("ROS_HOME", tempfile.mkdtemp(prefix="itasc-test-ros-home-"))


class _MachineShare:
    """A readers-writer lock over the machine for the xdist workers of one run (``flock`` on two files in
    ``folder``): a file's tests hold it shared, an ``exclusive`` file's hold it alone, from the file's first
    test to its last. The turnstile gives a waiting exclusive file the next turn."""

    def __init__(self, folder: str):
        self._turnstile = open(os.path.join(folder, "turnstile"), "a+")
        self._room = open(os.path.join(folder, "room"), "a+")

    def enter(self, exclusive: bool) -> None:
        fcntl.flock(self._turnstile, fcntl.LOCK_EX)
        if not exclusive:
            fcntl.flock(self._turnstile, fcntl.LOCK_UN)
        fcntl.flock(self._room, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)

    def leave(self) -> None:
        fcntl.flock(self._room, fcntl.LOCK_UN)
        fcntl.flock(self._turnstile, fcntl.LOCK_UN)


_SHARE = pytest.StashKey[_MachineShare]()  # a worker's lock
_SHARE_FOLDER = pytest.StashKey[str]()  # the controller's folder of it, for the run's workers
_HELD = pytest.StashKey[object]()  # the module whose turn a worker holds


def pytest_configure(config: pytest.Config) -> None:
    folder = getattr(config, "workerinput", {}).get("itasc_machine_share")
    if folder:
        config.stash[_SHARE] = _MachineShare(folder)


def pytest_unconfigure(config: pytest.Config) -> None:
    folder = config.stash.get(_SHARE_FOLDER, None)
    if folder:
        shutil.rmtree(folder, ignore_errors=True)


@pytest.hookimpl(optionalhook=True)
def pytest_configure_node(node) -> None:
    """xdist's controller: one lock folder for the run's workers."""
    stash = node.config.stash
    if _SHARE_FOLDER not in stash:
        stash[_SHARE_FOLDER] = tempfile.mkdtemp(prefix="itasc-test-share-")
    node.workerinput["itasc_machine_share"] = stash[_SHARE_FOLDER]


@pytest.hookimpl(wrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None):
    """Under xdist: the machine share taken at a file's first test and given back after its last."""
    stash = item.config.stash
    share = stash.get(_SHARE, None)
    if share is None:
        return (yield)
    if stash.get(_HELD, None) is not item.module:
        share.enter(exclusive=item.get_closest_marker("exclusive") is not None)
        stash[_HELD] = item.module
    try:
        return (yield)
    finally:
        if nextitem is None or nextitem.module is not item.module:
            share.leave()
            stash[_HELD] = None


@pytest.fixture(scope="session")
def ros_env() -> dict[str, str]:
    """Environment for child node processes: the same isolated domain as this test process."""
    env = dict(os.environ)
    env["PATH"] = f"{VENV_BIN}{os.pathsep}{env.get('PATH', '')}"
    env["PYTHONUNBUFFERED"] = "1"
    return env


class NodeProcess:
    """A real node process with its output captured to a log file."""

    def __init__(self, cmd: list[str], env: dict[str, str], log_path: Path):
        self.cmd = cmd
        self.log_path = log_path
        self._log = open(log_path, "wb")
        self.proc = subprocess.Popen(
            cmd, env=env, stdout=self._log, stderr=subprocess.STDOUT, start_new_session=True
        )

    def alive(self) -> bool:
        return self.proc.poll() is None

    def log(self) -> str:
        self._log.flush()
        return self.log_path.read_text(errors="replace")

    def stop(self, timeout: float = 5.0) -> int | None:
        """SIGINT the process group, then SIGKILL what is left."""
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGINT)
                self.proc.wait(timeout=timeout)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                pass
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.proc.wait()
        self._log.close()
        return self.proc.returncode


@contextlib.contextmanager
def node_processes(env: dict[str, str], folder: Path) -> Iterator:
    """``launch(cmd, name=..., env=...)`` starting node processes with their logs in ``folder``; every one
    is stopped on leaving the context (for a module-scoped fixture's run; tests take :func:`launch`)."""
    started: list[NodeProcess] = []
    default_env = env

    def _launch(cmd: list[str], name: str | None = None, env: dict[str, str] | None = None) -> NodeProcess:
        name = name or Path(cmd[0]).name
        p = NodeProcess(cmd, env or default_env, folder / f"{name}.{len(started)}.log")
        started.append(p)
        return p

    try:
        yield _launch
    finally:
        for p in reversed(started):
            p.stop()


@pytest.fixture
def launch(ros_env: dict[str, str], tmp_path: Path) -> Iterator:
    """``launch(cmd, name=...)`` starts a node process; all are stopped at teardown."""
    with node_processes(ros_env, tmp_path) as _launch:
        yield _launch


def sim_time_reader(name: str = "test_clock"):
    """``(close, sim_time)``: a /clock listener in its own rclpy context (the test leaves the default one
    untouched); ``sim_time()`` spins it once and returns the last sim time heard [s]."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node(name, context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    now = {"t": 0.0}

    def on_clock(msg: Clock) -> None:
        now["t"] = msg.clock.sec + 1e-9 * msg.clock.nanosec

    node.create_subscription(Clock, "/clock", on_clock, QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT))

    def sim_time() -> float:
        executor.spin_once(timeout_sec=0.05)
        return now["t"]

    def close() -> None:
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()

    return close, sim_time


def wait_for(predicate, timeout: float, period: float = 0.05, what: str = "condition",
             needs: Iterable[NodeProcess] = ()) -> None:
    """Poll ``predicate`` until true or fail the test after ``timeout`` seconds (wall clock), or as soon as
    one of the processes it ``needs`` has exited (with its log's tail): a lockstep sim whose solver died
    waits for a command that never comes, and the test would only learn of it at the timeout."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        for p in needs:
            if not p.alive():
                raise AssertionError(f"{p.log_path.name} exited (code {p.proc.returncode}) while waiting for "
                                     f"{what}:\n{p.log()[-3000:]}")
        time.sleep(period)
    raise AssertionError(f"timed out after {timeout:.1f} s waiting for {what}")


#: a lockstep sim of the paper's cell without people, cameras or scans: the contact and the laser only
QUIET_CELL = ["-p", "lockstep:=true", "-p", "real_time_factor:=0.0", "-p", "wait_for_subscribers:=2",
              "-p", "people_scenario:=none", "-p", "rates.camera1:=0.0", "-p", "rates.camera2:=0.0",
              "-p", "rates.scan:=0.0"]


def run_quiet_sim(launch, duration: float, solver: NodeProcess, *params: str) -> None:
    """Run the sim bridge (config/sim.yaml, :data:`QUIET_CELL`, ``params``) for ``duration`` sim seconds in
    lockstep with a running ``solver`` and check that both came through."""
    sim = launch([str(VENV_BIN / "itasc-sim-bridge"), "--duration", str(duration), "--ros-args", "--params-file",
                  str(CONFIG / "sim.yaml"), *QUIET_CELL, *params], name="sim")
    wait_for(lambda: not sim.alive(), timeout=600, what=f"the sim to finish its {duration} s", needs=(solver,))
    assert sim.proc.returncode == 0, sim.log()[-2000:]
    assert solver.alive(), solver.log()[-2000:]
    # a wait that ran out: the test's subscribers do not add up to wait_for_subscribers (30 s lost, a
    # recorder that may have missed the start)
    assert "starting without" not in sim.log(), sim.log()[-2000:]


#: the solver of the paper's task on sim time, one step per joint state: a lockstep run's
LOCKSTEP_SOLVER = [str(VENV_BIN / "itasc-solver"), "--ros-args", "--params-file", str(CONFIG / "solver.yaml"),
                   "-p", "use_sim_time:=true", "-p", "step_on_joint_states:=true"]


def start_recorder_and_solver(launch, bag: Path, topics: list[str]) -> tuple[NodeProcess, NodeProcess]:
    """``(recorder, solver)``: ``itasc-record`` of ``topics`` into ``bag`` and :data:`LOCKSTEP_SOLVER`, started
    with ``launch``; returns once the solver is ready."""
    rec = launch([str(VENV_BIN / "itasc-record"), "-o", str(bag), *topics, "--progress-interval", "0"],
                 name="record")
    solver = launch(LOCKSTEP_SOLVER, name="solver")
    wait_for(lambda: "solver ready" in solver.log(), timeout=120, what="the solver to start", needs=(solver,))
    return rec, solver


def true_contact_of(bag: Path):
    """The bag's :class:`~itasc_core.analysis.report.Series` and the probe against the true contour in it
    (:func:`~itasc_core.analysis.report.true_contact`) with config/'s contact stiffness (sim.yaml's
    ``ft.stiffness``), probe radius and plate thickness."""
    from itasc_core.analysis.report import _workpiece_thickness, gather, true_contact
    from itasc_core.description import cell
    from itasc_sim_bridge.config import load_sim_config

    s = gather(bag)
    stiffness = float(load_sim_config(CONFIG / "sim.yaml")["ft.stiffness"])
    return s, true_contact(s, stiffness, float(cell.load_cell_config()["probe"]["radius"]), _workpiece_thickness())


def declared_parameters(make_node) -> set[str]:
    """The names of the ROS parameters the node ``make_node()`` declares, besides ROS's own (``use_sim_time``,
    ``qos_overrides.*``)."""
    return set(parameters_changeable(make_node))


@contextlib.contextmanager
def node_in_own_context(make_node) -> Iterator:
    """The node ``make_node()`` makes, in a ROS context of its own, not spun; destroyed again (with its
    ``scene.close()``, if it has one) and the context shut down on leaving."""
    import rclpy
    import rclpy.node

    context = rclpy.Context()
    rclpy.init(context=context)
    init = rclpy.node.Node.__init__
    node = None
    try:
        rclpy.node.Node.__init__ = lambda self, name, **kw: init(self, name, context=context, **kw)
        node = make_node()
        rclpy.node.Node.__init__ = init
        yield node
    finally:
        rclpy.node.Node.__init__ = init
        if node is not None:
            scene = getattr(node, "scene", None)
            if scene is not None:
                scene.close()
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def parameters_changeable(make_node) -> dict[str, bool]:
    """The ROS parameters the node ``make_node()`` declares, besides ROS's own (``use_sim_time``,
    ``qos_overrides.*``), each with whether the running node takes a change of it (set again to its own
    value: a read-at-start-up parameter is refused). The node is made in a context of its own."""
    with node_in_own_context(make_node) as node:
        ros_own = {"use_sim_time", "start_type_description_service"}
        names = [n for n in node._parameters if n not in ros_own and not n.startswith("qos_overrides.")]
        return {n: node.set_parameters([node.get_parameter(n)])[0].successful for n in names}


def help_line_of(help_text: str, name: str) -> str | None:
    """The line of a ``--help`` parameter table that starts with ``name``, or ``None``."""
    return next((li for li in help_text.splitlines() if li.split()[:1] == [name]), None)


def assert_config_lists_declared(make_node, config_name: str, node_name: str, table) -> None:
    """``config/<config_name>`` lists (nested mappings as dotted names) every parameter ``make_node()``
    declares, and nothing else, and the node's ``--help`` ``table`` has the same names."""
    import yaml

    def flat(tree, prefix=""):
        return {n for k, v in tree.items() for n in (flat(v, f"{prefix}{k}.") if isinstance(v, dict)
                                                     else {f"{prefix}{k}"})}

    declared = declared_parameters(make_node)
    listed = flat(yaml.safe_load((CONFIG / config_name).read_text())[node_name]["ros__parameters"])
    assert declared - listed == set(), f"declared but not in config/{config_name}"
    assert listed - declared == set(), f"in config/{config_name} but not declared"
    assert declared == set(table), "declared but not in the --help table"


def assert_help_lists(executable: str, table) -> str:
    """``executable --help`` has a line per parameter of ``table`` (``name -> (default, unit, meaning)``) with
    its unit and default; returns the help text."""
    out = subprocess.run([str(VENV_BIN / executable), "--help"], capture_output=True, text=True, timeout=60,
                         check=True).stdout
    for name, (default, unit, _) in table.items():
        line = help_line_of(out, name)
        assert line is not None, name
        assert f"[{unit}]" in line and str(default) in line, line
    return out
