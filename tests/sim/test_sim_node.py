"""The sim bridge node over real DDS: contract topics, rates in sim time, QoS,
joint velocity commands (limits, watchdog, bad commands, foreign joint names
and per-robot topics), lockstep, /tf against Pinocchio, and a clean exit."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from conftest import wait_for

from itasc_core.description.cell import (
    build_cell_urdf,
    error_matrix,
    joint_names,
    load_cell_config,
    nominal_posture,
)
from itasc_sim_bridge.workpiece import Workpiece

ROOT = Path(__file__).resolve().parents[2]
SIM = [str(Path(sys.executable).parent / "itasc-sim-bridge")]
PARAMS = ["--ros-args", "--params-file", str(ROOT / "config" / "sim.yaml")]
LIGHT = ["-p", "rates.camera1:=0.0", "-p", "rates.camera2:=0.0", "-p", "rates.scan:=0.0",
         "-p", "people_scenario:=none"]
CONTRACT_JOINTS = joint_names(load_cell_config())

pytestmark = pytest.mark.ros


def _t(stamp) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


class Graph:
    """An in-process rclpy node that records what it hears; spun in its own thread."""

    def __init__(self):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = Node("sim_test_listener", context=self.ctx)
        self.msgs: dict[str, list] = defaultdict(list)
        self.lock = threading.Lock()
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self._stop = False
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while not self._stop:
            self.executor.spin_once(timeout_sec=0.02)

    def listen(self, topic: str, msg_type, qos: str = "reliable", callback=None):
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

        profile = {
            "sensor": QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT),
            "reliable": QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE),
            "latched": QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                  durability=DurabilityPolicy.TRANSIENT_LOCAL),
        }[qos]

        def cb(msg):
            with self.lock:
                self.msgs[topic].append(msg)
            if callback is not None:
                callback(msg)

        self.node.create_subscription(msg_type, topic, cb, profile)

    def publisher(self, topic: str, msg_type):
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        return self.node.create_publisher(msg_type, topic, QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))

    def get(self, topic: str) -> list:
        with self.lock:
            return list(self.msgs[topic])

    def close(self):
        self._stop = True
        self.thread.join(timeout=2.0)
        self.node.destroy_node()
        self.ctx.try_shutdown()


@pytest.fixture
def graph():
    g = Graph()
    yield g
    g.close()


def _joint_states(graph) -> list:
    from sensor_msgs.msg import JointState

    graph.listen("/joint_states", JointState)
    return []


def _latest_time(graph) -> float:
    js = graph.get("/joint_states")
    return _t(js[-1].header.stamp) if js else -1.0


def _command(values) -> object:
    from std_msgs.msg import Float64MultiArray

    return Float64MultiArray(data=[float(v) for v in values])


# --- rates, QoS, latched topics ------------------------------------------------------------
def test_every_contract_topic_at_its_rate_in_sim_time(launch, graph):
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseArray, WrenchStamped
    from nav_msgs.msg import Path as PathMsg
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import CameraInfo, Image, JointState, LaserScan, Range
    from std_msgs.msg import String

    sensor = {"/clock": (Clock, 250), "/ft_sensor/wrench": (WrenchStamped, 250),
              "/laser_distance/range": (Range, 50), "/scan": (LaserScan, 25),
              "/camera1/image_raw": (Image, 10), "/camera1/camera_info": (CameraInfo, 10),
              "/camera2/image_raw": (Image, 10), "/camera2/camera_info": (CameraInfo, 10)}
    reliable = {"/joint_states": (JointState, 250), "/sim/ground_truth/people": (PoseArray, 25),
                "/diagnostics": (DiagnosticArray, 1)}
    for topic, (typ, _) in sensor.items():
        graph.listen(topic, typ, "sensor")
    for topic, (typ, _) in reliable.items():
        graph.listen(topic, typ, "reliable")
    try:
        from tf2_msgs.msg import TFMessage
    except ImportError:  # generated at set-up; its own test skips with the reason
        TFMessage = None
    if TFMessage is not None:
        reliable["/tf"] = (TFMessage, 50)
        graph.listen("/tf", TFMessage, "reliable")
        graph.listen("/tf_static", TFMessage, "latched")
    graph.listen("/robot_description", String, "latched")
    graph.listen("/sim/ground_truth/contour", PathMsg, "latched")
    # the cameras rendered in the sim thread: out of lockstep each would render in a process of its own and
    # drop the frames that come due while it is busy, which on a loaded machine thins their sim-time rate
    sim = launch(SIM + PARAMS + ["-p", "async_cameras:=false"], name="sim_rates")
    # best effort and volatile topics have no history for a late subscriber, and discovery takes a
    # moment: each topic counts from its first message here, over at least 3 s of sim time
    everything = {**sensor, **reliable}
    wait_for(lambda: all(graph.get(t) for t in everything), 120.0, what="every topic", needs=(sim,))
    assert sim.alive(), sim.log()
    t_end = _latest_time(graph) + 3.1
    wait_for(lambda: _latest_time(graph) >= t_end, 120.0, what="3 s more of sim time", needs=(sim,))
    assert sim.alive(), sim.log()

    for topic, (_, rate) in everything.items():
        msgs = graph.get(topic)
        if topic == "/diagnostics":  # every node publishes there: keep the cell's own
            msgs = [m for m in msgs if any(st.name.startswith("sim_bridge") for st in m.status)]
        if topic == "/clock":
            stamps = sorted({_t(m.clock) for m in msgs})
        elif topic == "/tf":
            stamps = sorted({_t(m.transforms[0].header.stamp) for m in msgs})
        else:
            stamps = sorted({_t(m.header.stamp) for m in msgs})
        window = (stamps[0], t_end - 0.1)
        inside = np.array([s for s in stamps if window[0] <= s <= window[1]])
        # the rate in sim time: the spacing of the stamps, and every stamp on the period's grid.
        # Counting would measure this loaded machine's delivery (best effort drops), not the cell.
        spacing = float(np.median(np.diff(inside)))
        assert 1.0 / spacing == pytest.approx(rate, rel=0.1), topic
        phase = inside * rate
        assert np.abs(phase - np.round(phase)).max() < 1e-6, f"{topic}: stamps off the {rate} Hz grid"
        assert len(inside) >= 0.5 * (window[1] - window[0]) * rate, f"{topic}: most messages lost"

    # contents that the contract fixes
    js = graph.get("/joint_states")[-1]
    assert list(js.name) == CONTRACT_JOINTS and len(js.position) == 12 and len(js.velocity) == 12
    img = graph.get("/camera2/image_raw")[-1]
    assert (img.encoding, img.width, img.height, img.header.frame_id) == ("rgb8", 320, 240, "camera2_optical_frame")
    assert len(img.data) == 320 * 240 * 3
    info = graph.get("/camera2/camera_info")[-1]
    assert info.header.stamp == img.header.stamp and info.k[0] > 0
    scan = graph.get("/scan")[-1]
    assert scan.header.frame_id == "laser_scanner" and len(scan.ranges) == 361
    assert scan.angle_max - scan.angle_min == pytest.approx(np.pi, rel=1e-6)
    assert any(np.isfinite(scan.ranges))
    rng = graph.get("/laser_distance/range")[-1]
    assert rng.header.frame_id == "laser_distance" and rng.radiation_type == Range.INFRARED
    assert rng.variance == pytest.approx(0.0005**2, rel=1e-3)  # laser_distance.noise_std of config/sim.yaml
    assert graph.get("/ft_sensor/wrench")[-1].header.frame_id == "ft_sensor"
    assert len(graph.get("/sim/ground_truth/people")[-1].poses) >= 1
    diag = [m for m in graph.get("/diagnostics") if m.status[0].name.startswith("sim_bridge")][-1]
    values = {kv.key: kv.value for kv in diag.status[0].values}
    assert float(values["rate_hz.joint_states"]) == pytest.approx(250.0)
    assert float(values["rate_hz.camera2/image"]) == pytest.approx(10.0)

    # latched topics reach a late subscriber; the description is the NOMINAL cell with the plate robot 1
    # carries (its bounding cylinder, collision only)
    wait_for(lambda: graph.get("/robot_description") and graph.get("/sim/ground_truth/contour"), 10.0,
             what="latched topics")
    plate = Workpiece.from_yaml(ROOT / "config" / "workpiece.yaml").bounding_cylinder()
    assert graph.get("/robot_description")[0].data == build_cell_urdf(load_cell_config(),
                                                                      carried={"workpiece": plate})
    path = graph.get("/sim/ground_truth/contour")[0]
    assert path.header.frame_id == "workpiece"
    xy = np.array([[p.pose.position.x, p.pose.position.y] for p in path.poses])
    perimeter = np.sum(np.linalg.norm(np.diff(np.vstack([xy, xy[:1]]), axis=0), axis=1))
    assert perimeter == pytest.approx(1.6, rel=0.01)
    assert xy[0] == pytest.approx([0.25, 0.0], abs=1e-9)

    # QoS as in the contract table
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    def qos(topic):
        infos = graph.node.get_publishers_info_by_topic(topic)
        assert infos, topic
        return infos[0].qos_profile

    for topic in sensor:
        assert qos(topic).reliability == ReliabilityPolicy.BEST_EFFORT, topic
    for topic in reliable:
        assert qos(topic).reliability == ReliabilityPolicy.RELIABLE, topic
    latched = ["/robot_description", "/sim/ground_truth/contour"] + (["/tf_static"] if TFMessage else [])
    for topic in latched:
        assert qos(topic).durability == DurabilityPolicy.TRANSIENT_LOCAL, topic
    if TFMessage is not None:
        assert qos("/tf").reliability == ReliabilityPolicy.RELIABLE  # (the graph does not report depth)
        children = {tr.child_frame_id for m in graph.get("/tf_static") + graph.get("/tf") for tr in m.transforms}
        contract = {"robot1_base_link", "robot1_tool0", "workpiece", "camera1_optical_frame", "robot2_base_link",
                    "robot2_tool0", "ft_sensor", "probe", "camera2_optical_frame", "laser_distance", "laser_scanner"}
        assert contract <= children


# --- commands ---------------------------------------------------------------------------------
def _send_for(pub, values, graph, sim_seconds: float, period: float = 0.01) -> float:
    """Publish ``values`` every ``period`` wall seconds until ``sim_seconds`` of sim time passed."""
    t0 = _latest_time(graph)
    while _latest_time(graph) < t0 + sim_seconds:
        pub.publish(_command(values))
        time.sleep(period)
    return _latest_time(graph)


def _series(graph, names, joint):
    js = graph.get("/joint_states")
    i = list(js[0].name).index(joint) if isinstance(joint, str) else joint
    t = np.array([_t(m.header.stamp) for m in js])
    q = np.array([m.position for m in js])
    v = np.array([m.velocity for m in js])
    return t, q, v, i


def test_velocity_commands_limits_watchdog_and_bad_commands(launch, graph):
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import Float64MultiArray

    _joint_states(graph)
    graph.listen("/diagnostics", DiagnosticArray)
    pub = graph.publisher("/joint_velocity_controller/commands", Float64MultiArray)
    sim = launch(SIM + PARAMS + LIGHT, name="sim_cmd")
    wait_for(lambda: _latest_time(graph) > 0.2, 60.0, what="joint states")
    wait_for(lambda: graph.node.count_subscribers("/joint_velocity_controller/commands") > 0, 10.0,
             what="the command subscription")
    q0 = np.array(graph.get("/joint_states")[-1].position)

    # bad commands: wrong length, NaN, inf -- nothing moves
    for bad in ([0.1] * 5, [0.1] * 11 + [float("nan")], [float("inf")] + [0.0] * 11):
        _send_for(pub, bad, graph, 0.15)
    for m in graph.get("/joint_states"):
        assert np.array(m.position) == pytest.approx(q0, abs=0.0) and not np.any(m.velocity)
    wait_for(lambda: "rejected command" in sim.log(), 5.0, what="a log line about the rejected commands")

    def rejected_counts() -> tuple[str, str] | None:
        for m in reversed(graph.get("/diagnostics")):
            if m.status[0].name.startswith("sim_bridge"):
                values = {kv.key: kv.value for kv in m.status[0].values}
                counted = sum(int(values.get(f"warnings.command_{kind}", 0)) for kind in ("length", "nonfinite"))
                return values["commands_rejected"], str(counted)
        return None

    # every rejected command counted on /diagnostics, though the log line is throttled
    wait_for(lambda: rejected_counts() is not None and int(rejected_counts()[0]) >= 3, 10.0,
             what="diagnostics counting the rejected commands")
    rejected, counted = rejected_counts()
    assert counted == rejected

    # a short burst on one joint, then silence: the watchdog brakes it within 100 ms + braking
    n0 = len(graph.get("/joint_states"))
    cmd = np.zeros(12)
    cmd[0] = 0.2
    t_last = _send_for(pub, cmd, graph, 0.3)
    wait_for(lambda: _latest_time(graph) > t_last + 0.5, 30.0, what="0.5 s after the last command")
    t, q, v, _ = _series(graph, CONTRACT_JOINTS, 0)
    t, q, v = t[n0:], q[n0:], v[n0:]
    assert np.all(q[:, 1:] == q0[1:]), "only the commanded joint may move"
    assert q[-1, 0] > q0[0] and v[-1, 0] == 0.0
    # the last command left at t_last (sim); delivery takes a few ms at real-time factor 1 (0.1 s of slack
    # for a loaded machine), then 100 ms of watchdog and 0.05 s of braking
    stopped = t[(t > t_last) & (v[:, 0] == 0.0)]
    assert stopped.size and stopped[0] <= t_last + 0.1 + 0.2 / 4.0 + 0.1
    assert sim.alive(), sim.log()


def test_commanded_motion_is_the_integral_within_velocity_and_acceleration_limits(launch, graph):
    """In lockstep (one command per joint state, like a solver) the motion is exact and repeatable."""
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    pub = graph.publisher("/joint_velocity_controller/commands", Float64MultiArray)
    j0, j4 = 0, CONTRACT_JOINTS.index("robot2_joint_4")

    def solver(msg):
        cmd = np.zeros(12)
        if _t(msg.header.stamp) < 1.0 - 1e-9:
            cmd[j0] = 0.2     # robot1_joint_1, under its 1.92 rad/s limit
            cmd[j4] = 10.0    # robot2_joint_4, above its 3.142 rad/s limit
        pub.publish(_command(cmd))

    graph.listen("/joint_states", JointState, callback=solver)
    sim = launch(SIM + PARAMS + LIGHT + ["-p", "lockstep:=true", "-p", "lockstep_timeout:=60.0",
                                          "-p", "real_time_factor:=0.0"], name="sim_exact")
    wait_for(lambda: graph.node.count_subscribers("/joint_velocity_controller/commands") > 0, 60.0,
             what="the command subscription")
    # the first joint state may have gone out before our subscription matched: then answer it here
    time.sleep(1.0)
    if len(graph.get("/joint_states")) <= 1:
        solver(JointState())  # stamp 0: the first period's command
    wait_for(lambda: _latest_time(graph) >= 2.0 - 1e-9, 120.0, what="2 s of lockstep")
    js = [m for m in graph.get("/joint_states") if _t(m.header.stamp) > 0.0]
    # the t = 0 state is the nominal posture at rest (it may have gone out before we listened)
    t = np.array([0.0] + [_t(m.header.stamp) for m in js])
    q = np.array([nominal_posture(load_cell_config())] + [m.position for m in js])
    v = np.array([np.zeros(12)] + [m.velocity for m in js])
    assert np.diff(t) == pytest.approx(np.full(len(t) - 1, 0.004), abs=1e-9)
    k = np.flatnonzero(t >= 2.0 - 1e-9)[0]
    others = np.delete(np.arange(12), [j0, j4])
    assert np.all(q[: k + 1, others] == q[0, others]), "only the commanded joints may move"
    # robot1_joint_1: ramp at 4 rad/s^2 to 0.2, cruise until 1 s, ramp down: exactly 0.2 * 1 s
    a0 = 4.0
    assert v[:, j0].max() == pytest.approx(0.2, abs=1e-12)
    assert np.all(np.abs(np.diff(v[: k + 1, j0])) <= a0 * 0.004 + 1e-12), "acceleration limit"
    assert q[k, j0] - q[0, j0] == pytest.approx(0.2 * 1.0, abs=1e-9)
    assert v[k, j0] == 0.0
    # robot2_joint_4: clipped to the URDF's velocity limit; ramps at 6 rad/s^2 both ways
    vmax, a4 = 3.142, 6.0
    assert v[:, j4].max() == pytest.approx(vmax, abs=1e-9)
    assert q[k, j4] - q[0, j4] == pytest.approx(vmax * 1.0, abs=1e-6)
    assert v[k, j4] == 0.0
    # the position is the integral of the reported velocities
    integral = np.sum(0.5 * (v[1 : k + 1] + v[:k]) * np.diff(t[: k + 1])[:, None], axis=0)
    assert q[k] - q[0] == pytest.approx(integral, abs=max(a0, a4) * 0.004**2)
    assert sim.alive(), sim.log()


def test_foreign_joint_names_and_per_robot_command_topics(launch, graph):
    from std_msgs.msg import Float64MultiArray

    _joint_states(graph)
    foreign = [f"joint_a{i}" for i in range(1, 7)] + [f"joint_b{i}" for i in range(1, 7)]
    pub2 = graph.publisher("/robot2/commands", Float64MultiArray)
    pub1 = graph.publisher("/robot1/commands", Float64MultiArray)
    sim = launch(SIM + PARAMS + LIGHT + [
        "-p", f"joint_names:=[{','.join(foreign)}]",
        "-p", "command_topics:=[/robot1/commands,/robot2/commands]"], name="sim_foreign")
    wait_for(lambda: _latest_time(graph) > 0.2, 60.0, what="joint states")
    wait_for(lambda: graph.node.count_subscribers("/robot2/commands") > 0, 10.0, what="the subscriptions")
    assert list(graph.get("/joint_states")[-1].name) == foreign
    q0 = np.array(graph.get("/joint_states")[-1].position)
    _send_for(pub1, [0.3] * 12, graph, 0.2)  # 12 values on a 6-joint topic: rejected
    assert np.array(graph.get("/joint_states")[-1].position) == pytest.approx(q0, abs=0.0)
    _send_for(pub2, [0.3, 0, 0, 0, 0, 0], graph, 0.5)
    q = np.array(graph.get("/joint_states")[-1].position)
    moved = np.flatnonzero(q != q0)
    assert moved.tolist() == [foreign.index("joint_b1")]
    assert q[6] > q0[6] + 0.05
    assert sim.alive(), sim.log()


def test_lockstep_waits_for_each_command_and_is_exact(launch, graph):
    from std_msgs.msg import Float64MultiArray

    pub = graph.publisher("/joint_velocity_controller/commands", Float64MultiArray)
    cmd = np.zeros(12)
    j = CONTRACT_JOINTS.index("robot2_joint_2")
    cmd[j] = 0.1
    from sensor_msgs.msg import JointState

    # a solver in lockstep: one command for every joint state
    graph.listen("/joint_states", JointState, callback=lambda _m: pub.publish(_command(cmd)) if armed.is_set()
                 else None)
    armed = threading.Event()
    sim = launch(SIM + PARAMS + LIGHT + ["-p", "lockstep:=true", "-p", "lockstep_timeout:=60.0",
                                          "-p", "real_time_factor:=0.0"], name="sim_lockstep")
    wait_for(lambda: graph.node.count_subscribers("/joint_velocity_controller/commands") > 0, 60.0,
             what="the command subscription")
    time.sleep(1.0)
    # only the t = 0 state (if it came after our subscription matched)
    assert len(graph.get("/joint_states")) <= 1, "without commands the lockstep cell must not advance"
    assert all(_t(m.header.stamp) == 0.0 for m in graph.get("/joint_states"))
    armed.set()
    pub.publish(_command(cmd))
    wait_for(lambda: _latest_time(graph) >= 0.2 - 1e-9, 60.0, what="50 lockstep periods")
    armed.clear()
    js = graph.get("/joint_states")
    t = np.array([_t(m.header.stamp) for m in js])
    assert np.diff(t) == pytest.approx(np.full(len(t) - 1, 0.004), abs=1e-9), "one period per command"
    # deterministic: the ramp at 3 rad/s^2 (robot2_joint_2) from the first period on, then cruise
    k = np.flatnonzero(t >= 0.2 - 1e-9)[0]
    a, v = 3.0, 0.1
    travel = v * t[k] - v * v / (2 * a)
    q0 = nominal_posture(load_cell_config())[j]  # the cell starts at rest in the nominal posture
    assert js[k].position[j] - q0 == pytest.approx(travel, abs=a * 0.001**2)
    assert sim.alive(), sim.log()



def test_lockstep_renders_every_frame_beside_the_physics_and_publishes_it_after_its_latency(launch, graph):
    """In lockstep the cameras render in their own processes: no frame due is dropped (even while the
    render process starts), each is stamped with its own time and published ``lockstep_camera_latency``
    after it, between the joint states of then and of the next control period."""
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import Image, JointState
    from std_msgs.msg import Float64MultiArray

    pub = graph.publisher("/joint_velocity_controller/commands", Float64MultiArray)
    last_js = {"t": -1.0}
    arrivals: list[tuple[float, float]] = []  # (frame stamp, latest joint state stamp when it came)

    def on_js(m) -> None:
        last_js["t"] = _t(m.header.stamp)
        pub.publish(_command(np.zeros(12)))

    graph.listen("/joint_states", JointState, callback=on_js)
    graph.listen("/camera2/image_raw", Image, qos="sensor",
                 callback=lambda m: arrivals.append((_t(m.header.stamp), last_js["t"])))
    graph.listen("/diagnostics", DiagnosticArray)
    sim = launch(SIM + PARAMS + ["-p", "lockstep:=true", "-p", "lockstep_timeout:=60.0", "-p", "rates.camera1:=0.0",
                                 "-p", "rates.scan:=0.0", "-p", "people_scenario:=none", "-p", "real_time_factor:=0.0",
                                 "-p", "lockstep_camera_latency:=0.02"], name="sim_lockstep_cameras")
    wait_for(lambda: graph.node.count_subscribers("/joint_velocity_controller/commands") > 0, 60.0,
             what="the command subscription")
    time.sleep(1.0)
    pub.publish(_command(np.zeros(12)))  # the t = 0 joint state may have gone out before we listened
    wait_for(lambda: _latest_time(graph) >= 2.05, 180.0, what="2 s of lockstep with camera 2", needs=(sim,))
    stamps = sorted({round(t, 6) for t, _ in arrivals})
    # frames due at 0.0, 0.1, ... (10 Hz): the last ones published by 2.0 s are all there, none skipped
    assert stamps and stamps[-1] >= 1.9 - 1e-9, stamps
    assert np.diff(stamps) == pytest.approx(0.1, abs=1e-9), stamps
    for stamp, js_t in arrivals:
        # published right after the joint state of 0.02 s after it (one period either way: two topics may
        # reach this listener in either order)
        assert stamp + 0.016 - 1e-9 <= js_t <= stamp + 0.024 + 1e-9, (stamp, js_t)
    diag = [{kv.key: kv.value for kv in st.values} for m in graph.get("/diagnostics") for st in m.status
            if st.name.startswith("sim")]
    assert diag and diag[-1].get("frames_dropped.camera2") == "0", diag[-1:]
    assert sim.alive(), sim.log()

# --- /tf ------------------------------------------------------------------------------------------
def _tf_matrix(tr) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    T = np.eye(4)
    r = tr.transform.rotation
    T[:3, :3] = Rotation.from_quat([r.x, r.y, r.z, r.w]).as_matrix()
    p = tr.transform.translation
    T[:3, 3] = [p.x, p.y, p.z]
    return T


def _world_poses(static: list, dynamic: list) -> dict[str, np.ndarray]:
    edges = {tr.child_frame_id: (tr.header.frame_id, _tf_matrix(tr)) for tr in static + dynamic}
    out = {"world": np.eye(4)}

    def pose(f):
        if f not in out:
            parent, T = edges[f]
            out[f] = pose(parent) @ T
        return out[f]

    for f in edges:
        pose(f)
    return out


def _collect_tf(launch, graph, extra: list[str], name: str):
    tf2 = pytest.importorskip("tf2_msgs.msg", reason="tf2_msgs not generated yet (make setup)")
    _joint_states(graph)
    graph.listen("/tf_static", tf2.TFMessage, "latched")
    graph.listen("/tf", tf2.TFMessage, "reliable")
    sim = launch(SIM + PARAMS + LIGHT + extra, name=name)

    def pair():
        # each reader matches the sim's writer on its own: the first samples of one topic may be missed
        stamps = {_t(m.header.stamp): m for m in graph.get("/joint_states")}
        both = [m for m in graph.get("/tf") if _t(m.transforms[0].header.stamp) in stamps]
        return (both[-1], stamps[_t(both[-1].transforms[0].header.stamp)]) if both else None

    wait_for(lambda: pair() is not None and graph.get("/tf_static"), 60.0,
             what="/tf_static and a /tf message with a joint state of its stamp", needs=[sim])
    assert sim.alive(), sim.log()
    tf, js_msg = pair()
    js = [js_msg]
    static = [tr for m in graph.get("/tf_static") for tr in m.transforms]
    return _world_poses(static, list(tf.transforms)), np.array(js[0].position)


FRAMES = ["robot1_base_link", "robot1_tool0", "workpiece", "camera1_optical_frame", "robot2_base_link",
          "robot2_tool0", "ft_sensor", "probe", "camera2_optical_frame", "laser_distance", "laser_scanner"]


def _pinocchio(urdf: str, q: np.ndarray) -> dict[str, np.ndarray]:
    import pinocchio as pin

    model = pin.buildModelFromXML(urdf)
    data = model.createData()
    qq = pin.neutral(model)
    for n, v in zip(CONTRACT_JOINTS, q, strict=True):
        qq[model.idx_qs[model.getJointId(n)]] = v
    pin.framesForwardKinematics(model, data, qq)
    return {f: data.oMf[model.getFrameId(f)].homogeneous for f in FRAMES}


def test_tf_equals_pinocchio_fk_without_calibration_errors(launch, graph):
    zero = "[0.0,0.0,0.0,0.0,0.0,0.0]"
    poses, q = _collect_tf(launch, graph, ["-p", f"calibration.robot2_base:={zero}",
                                           "-p", f"calibration.workpiece:={zero}"], "sim_tf0")
    fk = _pinocchio(build_cell_urdf(load_cell_config()), q)
    for f in FRAMES:
        # PyBullet's single-precision link frames: 1e-6
        assert poses[f] == pytest.approx(fk[f], abs=1e-6), f


def test_tf_differs_from_the_nominal_model_by_exactly_the_errors(launch, graph):
    e_base = [0.02, -0.01, 0.003, 0.004, -0.006, 0.015]
    e_wp = [0.001, -0.002, 0.004, 0.01, -0.008, 0.003]
    poses, q = _collect_tf(launch, graph, [
        "-p", f"calibration.robot2_base:=[{','.join(map(str, e_base))}]",
        "-p", f"calibration.workpiece:=[{','.join(map(str, e_wp))}]"], "sim_tf1")
    fk = _pinocchio(build_cell_urdf(load_cell_config()), q)
    assert poses["robot2_base_link"] == pytest.approx(fk["robot2_base_link"] @ error_matrix(e_base), abs=1e-6)
    T_nominal = np.linalg.inv(fk["robot1_tool0"]) @ fk["workpiece"]
    T_true = np.linalg.inv(poses["robot1_tool0"]) @ poses["workpiece"]
    assert T_true == pytest.approx(T_nominal @ error_matrix(e_wp), abs=1e-6)
    # robot 1's chain is untouched by robot 2's base error, and robot 2's flange moves with its base
    assert poses["robot1_tool0"] == pytest.approx(fk["robot1_tool0"], abs=1e-6)
    T_b = np.linalg.inv(poses["robot2_base_link"]) @ poses["robot2_tool0"]
    assert T_b == pytest.approx(np.linalg.inv(fk["robot2_base_link"]) @ fk["robot2_tool0"], abs=1e-6)


# --- CLI ------------------------------------------------------------------------------------------
def test_help_exits_zero_without_ros():
    r = subprocess.run(SIM + ["--help"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 0 and "--duration" in r.stdout


def test_bad_option_exits_non_zero_with_a_message():
    r = subprocess.run(SIM + ["--duration", "soon"], capture_output=True, text=True, timeout=30)
    assert r.returncode != 0 and "--duration" in r.stderr


def test_a_bad_outage_exits_non_zero_naming_the_entry():
    bad = ["-p", 'outages:=["ft_sensor:2.0:1.0", "ft:3:1"]']
    r = subprocess.run(SIM + ["--duration", "0.1"] + PARAMS + LIGHT + bad, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "outages entry 'ft:3:1'" in r.stderr and "no sensor 'ft'" in r.stderr, r.stderr


def test_duration_stops_cleanly(launch):
    sim = launch(SIM + ["--duration", "0.5"] + PARAMS + LIGHT + ["-p", "real_time_factor:=0.0"], name="sim_dur")
    wait_for(lambda: not sim.alive(), 60.0, what="the sim to stop after 0.5 s of sim time")
    assert sim.proc.returncode == 0, sim.log()
    assert "stopped at sim time 0.500" in sim.log()


def test_in_lockstep_time_zero_waits_for_every_listed_topic_and_the_controller(launch, graph):
    """``wait_for_topics`` names the topics counted (here a tracker's /scan beside /joint_states); in
    lockstep time 0 also waits for a publisher on the command topic, so the first period is commanded."""
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState, LaserScan
    from std_msgs.msg import Float64MultiArray

    sim = launch(SIM + ["--duration", "1.2"] + PARAMS + LIGHT + [
        "-p", "rates.scan:=25.0", "-p", "real_time_factor:=0.0", "-p", "lockstep:=true",
        "-p", "lockstep_timeout:=5.0", "-p", "wait_for_subscribers:=1", "-p", "wait_for_subscribers_timeout:=120.0",
        "-p", 'wait_for_topics:=["/joint_states", "/scan"]'], name="sim_wait_lockstep")
    wait_for(lambda: "cell ready" in sim.log(), 120.0, what="the sim to start")
    graph.listen("/diagnostics", DiagnosticArray)
    time.sleep(1.0)
    assert sim.alive() and "matched on" not in sim.log(), sim.log()  # held: nobody listens yet
    graph.listen("/scan", LaserScan, "sensor")
    time.sleep(1.0)
    assert sim.alive() and "matched on" not in sim.log(), sim.log()  # /joint_states has no subscriber yet
    pub = []
    graph.listen("/joint_states", JointState, callback=lambda msg: [p.publish(_command(np.zeros(12))) for p in pub])
    time.sleep(1.0)
    assert sim.alive() and "matched on" not in sim.log(), sim.log()  # no controller yet
    pub.append(graph.publisher("/joint_velocity_controller/commands", Float64MultiArray))
    wait_for(lambda: not sim.alive(), 120.0, what="the sim to run its 1.2 s once all match")
    assert sim.proc.returncode == 0 and "1 subscriber(s) matched on /joint_states, /scan; a publisher on " \
        "/joint_velocity_controller/commands" in sim.log(), sim.log()
    time.sleep(0.5)
    assert _t(graph.get("/joint_states")[0].header.stamp) == 0.0
    sims = [s for m in graph.get("/diagnostics") for s in m.status if s.name.startswith("sim_bridge")]
    assert sims, "no diagnostics of the sim"
    values = {kv.key: kv.value for kv in sims[-1].values}
    assert values["lockstep_timeouts"] == "0" and int(values["commands_received"]) >= 250, values


def test_wait_for_subscribers_holds_time_zero_until_they_match(launch, graph):
    """Nothing but the latched topics before the controller inputs have their subscribers; then from t = 0."""
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState, Range

    sim = launch(SIM + ["--duration", "0.2"] + PARAMS + LIGHT + ["-p", "real_time_factor:=0.0",
                 "-p", "wait_for_subscribers:=1", "-p", "wait_for_subscribers_timeout:=120.0"], name="sim_wait")
    wait_for(lambda: "cell ready" in sim.log(), 120.0, what="the sim to start")
    time.sleep(1.0)
    assert sim.alive() and "matched on" not in sim.log(), sim.log()  # held: nobody listens yet
    graph.listen("/joint_states", JointState)
    graph.listen("/ft_sensor/wrench", WrenchStamped, "sensor")
    time.sleep(1.0)
    assert sim.alive() and "matched on" not in sim.log(), sim.log()  # still one input without a subscriber
    graph.listen("/laser_distance/range", Range, "sensor")
    wait_for(lambda: not sim.alive(), 60.0, what="the sim to run its 0.2 s once all three match")
    assert sim.proc.returncode == 0 and "1 subscriber(s) matched" in sim.log(), sim.log()
    time.sleep(0.5)
    for topic in ("/joint_states", "/ft_sensor/wrench", "/laser_distance/range"):
        stamps = [_t(m.header.stamp) for m in graph.get(topic)]
        assert stamps and stamps[0] == 0.0, (topic, stamps[:3])  # the first sample of the run reached us
