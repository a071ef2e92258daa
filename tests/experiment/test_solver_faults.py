"""Malformed and stale inputs reach a real solver process over DDS: each is refused, named in the log,
counted on ``/diagnostics``, and the robot is kept safe.

A test node in this process plays the cell: joint states at 250 Hz on the wall clock and, one at a time, a
malformed message of every kind the solver takes. The solver (its own process, the paper's task, wall
clock) must keep running, count each fault under its key (``warnings.<key>``), log it at most once a
second, and, once only joint states stamped ahead of the clock come, command zero velocities within three
control periods of the last good one.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Iterator

import numpy as np
import pytest
from conftest import CONFIG, VENV_BIN, wait_for

from itasc_core.description import cell

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.exclusive]
PERIOD = 0.004


class CellPlayer:
    """Publishes the solver's inputs and collects its commands and diagnostics, in its own rclpy context."""

    def __init__(self) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import Vector3Stamped, WrenchStamped
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState, Range
        from std_msgs.msg import Float64MultiArray

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("fault_player", context=self.context)
        sensor = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.types = {"js": JointState, "ft": WrenchStamped, "range": Range, "tangent": Vector3Stamped,
                      "person": Odometry}
        self.pub = {"js": self.node.create_publisher(JointState, "/joint_states", 10),
                    "ft": self.node.create_publisher(WrenchStamped, "/ft_sensor/wrench", sensor),
                    "range": self.node.create_publisher(Range, "/laser_distance/range", sensor),
                    "tangent": self.node.create_publisher(Vector3Stamped, "/contour/tangent", 10),
                    "person": self.node.create_publisher(Odometry, "/people/closest", 10)}
        self.commands: list[tuple[float, list[float]]] = []
        self.diagnostics: dict[str, str] = {}
        self.node.create_subscription(Float64MultiArray, "/joint_velocity_controller/commands",
                                      lambda m: self.commands.append((time.monotonic(), list(m.data))), 50)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)
        self.names = cell.joint_names()
        self.q = cell.nominal_posture()
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._spin = threading.Thread(target=self.executor.spin, daemon=True)
        self._spin.start()
        self.lock = threading.Lock()

    def _on_diag(self, msg) -> None:
        for st in msg.status:
            if st.name == "itasc/solver":
                self.diagnostics = {kv.key: kv.value for kv in st.values}

    def stamp(self, ahead: float = 0.0):
        from builtin_interfaces.msg import Time

        t = time.time() + ahead
        return Time(sec=int(t), nanosec=int((t - int(t)) * 1e9))

    def joint_state(self, ahead: float = 0.0, names=None, position=None, velocity=None):
        msg = self.types["js"]()
        msg.header.stamp = self.stamp(ahead)
        msg.name = list(self.names if names is None else names)
        msg.position = [float(v) for v in (self.q if position is None else position)]
        msg.velocity = [0.0] * len(self.names) if velocity is None else [float(v) for v in velocity]
        return msg

    def send(self, kind: str, msg) -> None:
        with self.lock:
            self.pub[kind].publish(msg)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def _stamped(player: CellPlayer, kind: str):
    msg = player.types[kind]()
    msg.header.stamp = player.stamp()
    return msg


def _malformed(player: CellPlayer) -> list[tuple[str, str, object]]:
    """(key the solver counts it under, input, message) for each malformed message."""
    nan, n = math.nan, len(player.names)
    rows = []
    q_nan = player.q.copy()
    q_nan[3] = nan
    rows.append(("js_nonfinite", "js", player.joint_state(position=q_nan)))
    rows.append(("js_nonfinite", "js", player.joint_state(velocity=[0.0] * (n - 1) + [nan])))
    rows.append(("js_length", "js", player.joint_state(position=player.q[:-1])))
    rows.append(("js_names", "js", player.joint_state(names=[f"other_{i}" for i in range(n)])))
    rows.append(("js_stamp_ahead", "js", player.joint_state(ahead=2.0)))
    ft = _stamped(player, "ft")
    ft.header.frame_id = "ft_sensor"
    ft.wrench.force.x = nan
    rows.append(("ft_bad", "ft", ft))
    for r in (nan, -0.2):
        rng = _stamped(player, "range")
        rng.min_range, rng.max_range, rng.range = 0.03, 0.6, r
        rows.append(("range_bad", "range", rng))
    for field in ("x", "y"):
        tan = _stamped(player, "tangent")
        tan.vector.z = 1.0
        setattr(tan.vector, field, nan)
        rows.append(("tangent_bad", "tangent", tan))
    person = _stamped(player, "person")
    person.header.frame_id = "world"
    person.pose.pose.position.x, person.pose.pose.position.y = 1.0, -1.5
    person.pose.covariance = [nan] * 36
    rows.append(("person_bad", "person", person))
    person_frame = _stamped(player, "person")
    person_frame.header.frame_id = "laser_scanner"
    rows.append(("person_frame", "person", person_frame))
    return rows


@contextlib.contextmanager
def solver_in_motion(launch) -> Iterator[tuple]:
    """``(solver, player, good)``: a solver process on the paper's task, fed joint states at 250 Hz while
    ``good["on"]`` (``good["last"]``: when the last went out), once its guarded approach commands motion;
    the stream and the player are stopped on leaving."""
    solver = launch([str(VENV_BIN / "itasc-solver"), "--ros-args", "--params-file", str(CONFIG / "solver.yaml")],
                    name="solver")
    wait_for(lambda: "solver ready" in solver.log(), timeout=120, what="the solver to start", needs=(solver,))
    player = CellPlayer()
    stop = threading.Event()
    good = {"last": 0.0, "on": True}

    def stream() -> None:
        while not stop.is_set():
            if good["on"]:
                player.send("js", player.joint_state())
                good["last"] = time.monotonic()
            time.sleep(PERIOD)

    thread = threading.Thread(target=stream, daemon=True)
    thread.start()
    try:
        wait_for(lambda: any(any(v != 0.0 for v in c) for _, c in player.commands), timeout=30,
                 what="the guarded approach's first commands", needs=(solver,))
        yield solver, player, good
    finally:
        stop.set()
        thread.join(timeout=2)
        player.close()


def test_every_malformed_input_is_refused_counted_and_the_robot_kept_safe(launch) -> None:
    with solver_in_motion(launch) as (solver, player, good):
        rows = _malformed(player)
        for _, kind, msg in rows:
            # the solver keeps the latest joint state only: no good one in between, or it replaces the bad one
            good["on"] = kind != "js"
            for _ in range(3):  # three of each: counted three times, logged once
                player.send(kind, msg)
                time.sleep(0.02)
            good["on"] = True
        time.sleep(2.5)  # the next /diagnostics
        counts = dict(player.diagnostics)
        for key in {k for k, _, _ in rows}:
            expected = 3 * sum(1 for k, _, _ in rows if k == key)
            assert int(counts.get(f"warnings.{key}", 0)) >= expected, (key, counts)
        log = solver.log()
        for key, text in (("js_stamp_ahead", "ahead of the clock"), ("ft_bad", "non-finite force"),
                          ("range_bad", "range nan outside"), ("person_bad", "non-finite position, velocity or "
                                                                            "covariance")):
            assert log.count(text) == 1, (key, text)  # logged once, though it came three times
        assert solver.alive()

        # only joint states stamped ahead of the clock from now on: zero within 3 periods of the last good one
        good["on"] = False
        time.sleep(0.05)
        last_good = good["last"]
        for _ in range(100):
            player.send("js", player.joint_state(ahead=2.0))
            time.sleep(PERIOD)
        # the commands of the three periods after it may still move; any that arrives later (allowing 10 ms
        # for the transport on a loaded machine) is zero
        late = [c for t, c in player.commands if t > last_good + 3 * PERIOD + 0.010]
        moving = [c for c in late if any(v != 0.0 for v in c)]
        assert late and not moving, f"{len(moving)} of {len(late)} later commands still move"
        assert solver.alive()
        assert np.isfinite([v for _, c in player.commands for v in c]).all()


def test_a_solver_stopped_by_ctrl_c_leaves_the_robot_at_rest(launch) -> None:
    """SIGINT while the solver commands motion: it exits 0 and its last command is zero velocity."""
    with solver_in_motion(launch) as (solver, player, _):
        code = solver.stop(timeout=10.0)
        log = solver.log_path.read_text(errors="replace")
        assert code == 0, log
        time.sleep(0.3)  # the last command's transport
        assert player.commands[-1][1] == [0.0] * len(player.names), player.commands[-1]
        assert "Traceback" not in log
