"""The sim bridge node: the simulated robot cell (:class:`Scene`) on the ROS 2 graph.

Publishes the cell's topics of the interface contract (docs/design.md)
with sim-time stamps and accepts joint velocity commands. The
simulation runs in its own thread, in control periods of one ``/joint_states``
period (4 physics steps at the defaults); the executor runs in the main
thread and only stores the commands, which the sim thread applies at the next
control period. With ``lockstep`` the sim thread waits (up to
``lockstep_timeout`` wall seconds) after each ``/joint_states`` for the next
command, so a slow solver on a loaded machine sees the same run as a fast one.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from collections import defaultdict
from collections.abc import Sequence
from typing import Any

import numpy as np
from rclpy.node import Node

from itasc_core.nodes.shell import Throttle, descriptor, exit_status, parameter_help, qos, run, split_ros_args
from itasc_sim_bridge.config import CAMERA_RATE, parameter_table, parse_outages
from itasc_sim_bridge.render_worker import FrameTimeout

USAGE = """usage: itasc-sim-bridge [--duration S] [--help] [--ros-args --params-file config/sim.yaml ...]

The simulated iTASC robot cell (PyBullet): by default the paper's two 6-DOF arms, the workpiece,
people, F/T sensor, laser distance sensor, laser scanner and two cameras, published as ROS 2
topics in sim time (/clock); another cell_config has the parts its description names.

options:
  --duration S   stop after S seconds of sim time (overrides the `duration` parameter; 0 = run until Ctrl-C)
  -h, --help     print this help and exit

"""

#: after the table: the parameters a cell adds
CELL_PARAMETERS = f"""\
  rates.<camera>  {CAMERA_RATE:<14}  [Hz] each further camera of the cell (a frame <camera>_optical_frame in
                  its cell_config): /<camera>/image_raw and camera_info
Rates are in sim time and must divide physics_rate; 0 switches a topic off."""


def usage() -> str:
    """The ``--help`` text: options, then every parameter with default, unit and meaning."""
    table = parameter_help(parameter_table(), "ROS parameters (--ros-args -p NAME:=VALUE, or --params-file "
                                              "config/sim.yaml):")
    return f"{USAGE.rstrip()}\n\n{table}\n{CELL_PARAMETERS}"


def parse_own_args(own: Sequence[str]) -> dict[str, Any]:
    """``--duration S`` and ``--help``; raises ``SystemExit(2)`` with a message on anything else."""
    out: dict[str, Any] = {"help": False, "duration": None}
    it = iter(own)
    for a in it:
        if a in ("-h", "--help"):
            out["help"] = True
        elif a == "--duration" or a.startswith("--duration="):
            v = a.split("=", 1)[1] if "=" in a else next(it, None)
            try:
                out["duration"] = float(v)
            except (TypeError, ValueError):
                raise SystemExit(f"itasc-sim-bridge: --duration needs a number of seconds, got {v!r}") from None
            if not math.isfinite(out["duration"]) or out["duration"] < 0:
                raise SystemExit("itasc-sim-bridge: --duration must be >= 0")
        else:
            raise SystemExit(f"itasc-sim-bridge: unknown option {a!r} (see --help)")
    return out


def period_steps(rate: float, physics_rate: float, name: str) -> int:
    """Physics steps between two publications at ``rate`` Hz; 0 = off. Must divide exactly."""
    if rate <= 0.0:
        return 0
    n = physics_rate / rate
    if abs(n - round(n)) > 1e-9 or round(n) < 1:
        raise ValueError(f"{name} = {rate} Hz does not divide physics_rate = {physics_rate} Hz")
    return int(round(n))


def command_fault(values: np.ndarray, want: int) -> tuple[str, str] | None:
    """``(key, text)`` naming what is wrong with a command of ``values`` for ``want`` joints, or ``None``:
    ``command_length`` for a wrong number of values, ``command_nonfinite`` for NaN or inf ones."""
    if values.shape != (want,):
        return "command_length", f"{values.size} values, expected {want}"
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        return "command_nonfinite", ", ".join(f"data[{i}] = {values[i]}" for i in bad[:3])
    return None


def command_layout(
    contract: Sequence[str], names: Sequence[str], topics: Sequence[str]
) -> tuple[list[int], list[list[int]]]:
    """Map the configured ``joint_names`` and ``command_topics`` onto the contract joint order.

    Returns the contract index of each configured name and, per topic, the
    contract indices its values drive. Names that are a permutation of the
    contract names are matched by name; other names (a foreign cell's
    ``joint_a1``..) rename the contract joints in order.
    """
    names = list(contract) if list(names) in ([""], []) else list(names)
    if len(names) != len(contract):
        raise ValueError(f"joint_names needs {len(contract)} names, got {len(names)}")
    if len(set(names)) != len(names):
        raise ValueError("joint_names has duplicates")
    idx = [contract.index(n) for n in names] if set(names) == set(contract) else list(range(len(contract)))
    if not topics or len(contract) % len(topics):
        raise ValueError(f"command_topics: {len(contract)} joints do not split evenly over {len(topics)} topics")
    m = len(contract) // len(topics)
    return idx, [idx[k * m:(k + 1) * m] for k in range(len(topics))]


class SimBridge(Node):
    """The ROS side of the cell: a node with the parameters, publishers, subscriptions and the sim thread.

    Run by :func:`itasc_core.nodes.shell.run`: :meth:`start` starts the sim
    thread, :attr:`done` is set when the run ends (its ``duration``, or a
    failure), and :meth:`shutdown` stops the thread and closes the cell.
    """

    def __init__(self, duration: float | None = None):
        """``duration``: sim seconds to run (overrides the ``duration`` parameter; 0 = until Ctrl-C)."""
        from itasc_sim_bridge.config import DEFAULTS, cell_parameters, merge
        from itasc_sim_bridge.scene import Scene

        super().__init__("sim_bridge")
        # every one read at start-up (a descriptor each: rclpy writes the parameter's name into it)
        values = {k: self.declare_parameter(k, v, descriptor(dynamic_typing=True)).value for k, v in DEFAULTS.items()}
        # the cell's own parameters (the rates of cameras other than camera1 and camera2)
        extra = cell_parameters(str(values["cell_config"]))
        values.update({k: self.declare_parameter(k, v, descriptor(dynamic_typing=True)).value
                       for k, v in extra.items()})
        self.params = prm = merge(values, extra)
        if duration is not None:
            prm["duration"] = duration
        self.log = self.get_logger()
        self.throttle = Throttle(self.log)

        self.scene = Scene(prm)
        self.names = names = list(prm["joint_names"])
        self.contract_index, self.topic_index = command_layout(
            self.scene.joint_names, names, prm["command_topics"]
        )
        if names in ([""], []):
            self.names = list(self.scene.joint_names)

        self.qos_sensor = qos("sensor")
        self.qos_reliable = qos("reliable")
        self.qos_latched = qos("latched")
        self._make_publishers()
        self._lock = threading.Condition()
        self._pending: dict[int, np.ndarray] = {}
        self._sent: dict[str, int] = defaultdict(int)
        self._sent_at_last_diag: tuple[float, dict[str, int]] = (0.0, {})
        self._fresh: set[int] = set()
        self.stats = {"commands": 0, "rejected": 0, "lockstep_timeouts": 0, "step_time": 0.0, "rtf": 0.0}
        from std_msgs.msg import Float64MultiArray

        self._command_subs = [
            self.create_subscription(
                Float64MultiArray, topic, lambda msg, k=k: self._on_command(k, msg), self.qos_reliable
            )
            for k, topic in enumerate(prm["command_topics"])
        ]
        pr = float(prm["physics_rate"])
        self.periods = {key[6:]: period_steps(float(prm[key]), pr, key) for key in prm if key.startswith("rates.")}
        for key in self.ABSENT_OFF:
            if key not in self.pub:
                self.periods[key] = 0  # the cell has no such sensor
        if self.periods["joint_states"] == 0:
            raise ValueError("rates.joint_states must be > 0: it is the control period")
        if not float(prm["max_lag"]) >= 0.0:
            raise ValueError(f"max_lag must be >= 0 (wall seconds behind real time), got {prm['max_lag']}")
        # the sensors an outage may silence: those the cell has, by their rates.<sensor> names
        silenceable = [k for k in self.ABSENT_OFF if k in self.pub] + list(self.scene.cameras)
        self.outages = parse_outages(prm["outages"], silenceable)
        self._silent: set[str] = set()  # the sensors an outage silences now
        self.done = threading.Event()
        self.failed: BaseException | None = None
        self._sim: threading.Thread | None = None
        # each camera renders in a process of its own (render_worker: the physics keeps its pace; in lockstep
        # the solver's step and the render share the two cores), started when its first frame is due for a
        # subscriber; in lockstep a frame is published a fixed sim time after its own
        self._async_cameras = bool(prm["async_cameras"])
        self._camera_latency_steps = self._lockstep_camera_latency(prm)
        self.renderers: dict[str, Any] = {}
        self._publish_latched()

    def _lockstep_camera_latency(self, prm: dict[str, Any]) -> int:
        """``lockstep_camera_latency`` in physics steps; ValueError unless it is >= 0 and shorter than
        every camera's period (the next frame comes due only after the last one was published)."""
        latency = float(prm["lockstep_camera_latency"])
        periods = [self.periods[cam] for cam in self.scene.cameras if self.periods.get(cam, 0) > 0]
        steps = round(latency * float(prm["physics_rate"])) if math.isfinite(latency) else -1
        if steps < 0 or (periods and steps >= min(periods)):
            raise ValueError(f"lockstep_camera_latency must be >= 0 s and less than the shortest camera period "
                             f"({min(periods, default=0) / float(prm['physics_rate']):.3f} s), got {latency}")
        return steps

    # --- publishers -----------------------------------------------------------------------
    def _make_publishers(self) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseArray, WrenchStamped
        from nav_msgs.msg import Path
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import CameraInfo, Image, JointState, LaserScan, Range
        from std_msgs.msg import String

        n = self
        sc = self.scene
        self.pub = {
            "joint_states": n.create_publisher(JointState, "/joint_states", self.qos_reliable),
            "clock": n.create_publisher(Clock, "/clock", self.qos_sensor),
            "robot_description": n.create_publisher(String, "/robot_description", self.qos_latched),
            "ground_truth_people": n.create_publisher(PoseArray, "/sim/ground_truth/people", self.qos_reliable),
            "diagnostics": n.create_publisher(DiagnosticArray, "/diagnostics", self.qos_reliable),
        }
        # the optional parts: a publisher only for what the cell has
        if sc.ft is not None:
            self.pub["ft_sensor"] = n.create_publisher(WrenchStamped, "/ft_sensor/wrench", self.qos_sensor)
        if sc.laser is not None:
            self.pub["laser_distance"] = n.create_publisher(Range, "/laser_distance/range", self.qos_sensor)
        if sc.scanner is not None:
            self.pub["scan"] = n.create_publisher(LaserScan, "/scan", self.qos_sensor)
        if sc.workpiece is not None:
            self.pub["ground_truth_contour"] = n.create_publisher(Path, "/sim/ground_truth/contour",
                                                                  self.qos_latched)
        for cam in self.scene.cameras:
            self.pub[f"{cam}/image"] = n.create_publisher(Image, f"/{cam}/image_raw", self.qos_sensor)
            self.pub[f"{cam}/info"] = n.create_publisher(CameraInfo, f"/{cam}/camera_info", self.qos_sensor)
        try:
            from tf2_msgs.msg import TFMessage
        except ImportError:
            self.log.warning("tf2_msgs is not installed: /tf and /tf_static are not published (run make setup)")
            self.tf_type = None
        else:
            self.tf_type = TFMessage
            self.pub["tf"] = n.create_publisher(TFMessage, "/tf", qos("reliable", depth=100))
            self.pub["tf_static"] = n.create_publisher(TFMessage, "/tf_static", self.qos_latched)

    def _stamp(self, t: float) -> Any:
        from builtin_interfaces.msg import Time

        ns = int(round(t * 1e9))
        return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def _publish_latched(self) -> None:
        from std_msgs.msg import String

        self._send("robot_description", String(data=self.scene.nominal_urdf))
        stamp = self._stamp(self.scene.time)
        if self.scene.workpiece is not None:
            self._send("ground_truth_contour", self._contour_path(stamp))
        if self.tf_type is not None:
            self._send("tf_static", self.tf_type(transforms=[
                self._transform(par, ch, stamp) for par, ch, fixed in self.scene.frames() if fixed
            ]))

    def _contour_path(self, stamp: Any) -> Any:
        """The workpiece's true contour as a Path in ``workpiece``, a pose every 5 mm of arc."""
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Path

        c = self.scene.workpiece.contour
        path = Path()
        path.header.frame_id = "workpiece"
        path.header.stamp = stamp
        n_pts = int(np.ceil(c.length / 0.005))  # a pose every 5 mm of arc
        s_all = np.arange(n_pts) * (c.length / n_pts)
        for xy, t in zip(c.point(s_all), c.tangent(s_all), strict=True):
            ps = PoseStamped()
            ps.header = path.header
            ps.pose.position.x, ps.pose.position.y = float(xy[0]), float(xy[1])
            # x along the tangent, z along the plate normal: a yaw about z
            yaw = math.atan2(t[1], t[0])
            ps.pose.orientation.z, ps.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
            path.poses.append(ps)
        return path

    def _transform(self, parent: str, child: str, stamp: Any) -> Any:
        from geometry_msgs.msg import TransformStamped
        from scipy.spatial.transform import Rotation

        T = self.scene.relative_pose(parent, child)
        msg = TransformStamped()
        msg.header.stamp = stamp
        msg.header.frame_id = parent
        msg.child_frame_id = child
        msg.transform.translation.x, msg.transform.translation.y, msg.transform.translation.z = map(
            float, T[:3, 3]
        )
        q = Rotation.from_matrix(T[:3, :3]).as_quat()
        r = msg.transform.rotation
        r.x, r.y, r.z, r.w = map(float, q)
        return msg

    # --- commands ---------------------------------------------------------------------------
    def _on_command(self, k: int, msg: Any) -> None:
        """Store a velocity command [rad/s] of topic ``k`` for the next control period; one of the wrong
        length or with a non-finite value is refused (counted, logged once a second per kind): the drives
        then go on as without a command, braking to rest ``command_timeout`` after the last good one."""
        values = np.asarray(msg.data, dtype=float)
        fault = command_fault(values, len(self.topic_index[k]))
        if fault is not None:
            self.stats["rejected"] += 1
            topic = self.params["command_topics"][k]
            self.throttle.warn(fault[0], f"rejected command on {topic}: {fault[1]}; the arms brake to rest "
                               f"{self.params['command_timeout']} s after the last good one")
            return
        with self._lock:
            self._pending[k] = values
            self._fresh.add(k)
            self.stats["commands"] += 1
            self._lock.notify_all()

    def _apply_commands(self) -> None:
        with self._lock:
            pending, self._pending = self._pending, {}
        for k, values in pending.items():
            self.scene.command(values, self.topic_index[k])

    def _wait_lockstep(self) -> None:
        need = set(range(len(self.topic_index)))
        deadline = time.monotonic() + float(self.params["lockstep_timeout"])
        with self._lock:
            while not need <= self._fresh and not self.done.is_set():
                left = deadline - time.monotonic()
                if left <= 0.0:
                    self.stats["lockstep_timeouts"] += 1
                    break
                self._lock.wait(min(left, 0.05))
            self._fresh.clear()

    # --- the sim thread ------------------------------------------------------------------------
    def start(self) -> None:
        """Start the sim thread (:meth:`run`); the node shell calls it once the parameters are checked."""
        prm = self.params
        people = self.scene.people.scenario.name if self.scene.people is not None else "none"
        self.log.info(
            f"cell ready: people '{people}', real_time_factor {prm['real_time_factor']}, "
            f"lockstep {prm['lockstep']}, duration {prm['duration'] or 'unlimited'} s, "
            f"commands on {', '.join(prm['command_topics'])}"
        )
        self._sim = threading.Thread(target=self.run, name="sim", daemon=True)
        self._sim.start()

    def run(self) -> None:
        """The sim loop; returns when ``duration`` is reached or :attr:`done` is set."""
        try:
            self._loop()
        except BaseException as e:  # noqa: BLE001 - reported by shutdown(), which gives exit status 1
            self.failed = e
        finally:
            self.done.set()

    #: sensors whose rate is 0 in a cell without them
    ABSENT_OFF = ("ft_sensor", "laser_distance", "scan")

    def _wait_for_subscribers(self) -> None:
        """Hold time 0 until every topic of ``wait_for_topics`` has ``wait_for_subscribers`` matched
        subscribers (the controller, a recorder, a sensor's processing node) and, in lockstep, every command
        topic a publisher.

        Without it a recorder that discovers the topics after the first
        control periods misses them, and a replay of the bag starts from a
        later state than the live run did; in lockstep the first periods
        step on without commands (each after ``lockstep_timeout``), and a
        tracker or vision node that starts late takes its first reading at
        another sim time: either way the run depends on how fast the
        processes started.
        """
        need = int(self.params["wait_for_subscribers"])
        if need <= 0:
            return
        by_topic = {p.topic_name: p for p in self.pub.values()}
        wanted = [t for t in self.params["wait_for_topics"] if t]
        absent = [t for t in wanted if t not in by_topic]
        if absent:
            self.log.info(f"wait_for_topics: this cell does not publish {', '.join(absent)}: not waited for")
        pubs = [by_topic[t] for t in wanted if t in by_topic]
        subs = self._command_subs if self.params["lockstep"] else []
        deadline = time.monotonic() + float(self.params["wait_for_subscribers_timeout"])
        while not self.done.is_set():
            counts = {p.topic_name: p.get_subscription_count() for p in pubs}
            short = {t: n for t, n in counts.items() if n < need}
            silent = [s.topic_name for s in subs if s.get_publisher_count() < 1]
            if not short and not silent:
                self.log.info(f"{need} subscriber(s) matched on {', '.join(counts)}"
                              + (f"; a publisher on {', '.join(s.topic_name for s in subs)}" if subs else ""))
                # matching is seen on the publisher's side first: give the readers' side time to match it
                self.done.wait(float(self.params["wait_for_subscribers_settle"]))
                return
            if time.monotonic() > deadline:
                self.log.warning(f"starting without {need} subscriber(s) on: "
                                 + ", ".join([f"{t} ({n})" for t, n in short.items()]
                                             + [f"{t} (no publisher)" for t in silent]))
                return
            time.sleep(0.02)

    def _loop(self) -> None:
        prm = self.params
        self._wait_for_subscribers()
        scene = self.scene
        per_control = self.periods["joint_states"]
        rtf = float(prm["real_time_factor"])
        max_lag = float(prm["max_lag"])
        duration = float(prm["duration"])
        self._note_outages(scene.time)
        self._publish_due(0)
        wall0, sim0 = time.monotonic(), scene.time
        stat_wall, stat_sim, busy = wall0, sim0, 0.0
        while not self.done.is_set():
            if prm["lockstep"]:
                self._wait_lockstep()
            t_busy = time.monotonic()
            self._apply_commands()
            for _ in range(per_control):
                scene.step()
                self._note_outages(scene.time)
                self._publish_due(scene.step_count)
            self._publish_rendered()
            now = time.monotonic()
            busy += now - t_busy
            if now - stat_wall >= 1.0:
                self.stats["rtf"] = (scene.time - stat_sim) / (now - stat_wall)
                self.stats["step_time"] = busy / max(1, round((scene.time - stat_sim) / scene.dt))
                stat_wall, stat_sim, busy = now, scene.time, 0.0
            if duration > 0.0 and scene.time >= duration - 1e-9:
                break
            if rtf > 0.0:
                wait, wall0, sim0 = real_time_pace(wall0, sim0, scene.time, rtf, time.monotonic(), max_lag)
                if wait > 0.0:
                    time.sleep(wait)

    def _send(self, key: str, msg: Any) -> None:
        self.pub[key].publish(msg)
        self._sent[key] += 1

    def _due(self, key: str, k: int) -> bool:
        n = self.periods.get(key, 0)
        return n > 0 and k % n == 0 and key not in self._silent

    def _note_outages(self, t: float) -> None:
        """The sensors the ``outages`` silence at sim time ``t`` [s] (:attr:`_silent`); each one's start and
        end logged."""
        if not self.outages:
            return
        silent = {o.sensor for o in self.outages if o.covers(t)}
        for sensor in sorted(silent - self._silent):
            self.log.info(f"outage: {sensor} silent from sim time {t:.3f} s")
        for sensor in sorted(self._silent - silent):
            self.log.info(f"outage: {sensor} back at sim time {t:.3f} s")
        self._silent = silent

    def _publish_due(self, k: int) -> None:
        t = self.scene.time
        stamp = self._stamp(t)
        if self._due("clock", k):
            from rosgraph_msgs.msg import Clock

            self._send("clock", Clock(clock=stamp))
        if self._due("ft_sensor", k):
            self._publish_ft(stamp)
        if self._due("laser_distance", k):
            self._publish_range(stamp)
        if self._due("scan", k):
            self._publish_scan(stamp)
        for cam in self.scene.cameras:
            if self._due(cam, k) and not (
                self.params["lazy_cameras"] and self.pub[f"{cam}/image"].get_subscription_count() == 0
                and self.pub[f"{cam}/info"].get_subscription_count() == 0
            ):
                if self._async_cameras:
                    if cam not in self.renderers:
                        from itasc_sim_bridge.render_worker import RenderWorker

                        self.renderers[cam] = RenderWorker(self.params, cam)
                    if self.params["lockstep"]:
                        self.renderers[cam].wait_ready()  # no frame dropped while it starts
                    self.renderers[cam].submit(k, self.scene.joints.q)
                else:
                    self._publish_image(cam, self.scene.render(cam), stamp)
        if self._due("tf", k) and self.tf_type is not None:
            self._send("tf", self.tf_type(transforms=[
                self._transform(par, ch, stamp) for par, ch, fixed in self.scene.frames() if not fixed
            ]))
        if self._due("ground_truth_people", k) and self.scene.people is not None:
            self._publish_people(stamp)
        if self._due("diagnostics", k):
            self._publish_diagnostics(stamp)
        # last: a lockstep client computing from this state sees every other sample of the instant
        if self._due("joint_states", k):
            from sensor_msgs.msg import JointState

            j = self.scene.joints
            msg = JointState(name=self.names)
            msg.header.stamp = stamp
            msg.position = j.q[self.contract_index].tolist()
            msg.velocity = j.qdot[self.contract_index].tolist()
            self._send("joint_states", msg)

    def _publish_ft(self, stamp: Any) -> None:
        from geometry_msgs.msg import WrenchStamped

        w = self.scene.ft_wrench()
        msg = WrenchStamped()
        msg.header.stamp = stamp
        msg.header.frame_id = "ft_sensor"
        f, tq = msg.wrench.force, msg.wrench.torque
        f.x, f.y, f.z, tq.x, tq.y, tq.z = map(float, w)
        self._send("ft_sensor", msg)

    def _publish_range(self, stamp: Any) -> None:
        from sensor_msgs.msg import Range

        las = self.scene.laser
        msg = Range(radiation_type=Range.INFRARED, field_of_view=las.field_of_view,
                    min_range=las.range_min, max_range=las.range_max, range=self.scene.laser_range(),
                    variance=las.noise_std**2)
        msg.header.stamp = stamp
        msg.header.frame_id = "laser_distance"
        self._send("laser_distance", msg)

    def _publish_scan(self, stamp: Any) -> None:
        from sensor_msgs.msg import LaserScan

        sc = self.scene.scanner
        ranges = self.scene.scan()
        msg = LaserScan(angle_min=sc.angle_min, angle_max=sc.angle_max, angle_increment=sc.angle_increment,
                        time_increment=0.0, scan_time=self.periods["scan"] * self.scene.dt,
                        range_min=sc.range_min, range_max=sc.range_max)
        msg.ranges = ranges.astype(np.float32).tolist()
        msg.header.stamp = stamp
        msg.header.frame_id = "laser_scanner"
        self._send("scan", msg)

    def _publish_rendered(self) -> None:
        """Publish the frames the render processes finished, stamped with the time they show; in lockstep
        each at the first control period ``lockstep_camera_latency`` after its own, waiting for it there."""
        for cam, worker in self.renderers.items():
            lockstep = self.params["lockstep"]
            if lockstep and (worker.pending is None
                             or self.scene.step_count < worker.pending + self._camera_latency_steps):
                continue
            try:
                done = worker.poll(timeout=worker.frame_timeout if lockstep else 0.0)
            except FrameTimeout as e:  # counted: render_timeouts.<cam>
                self.throttle.warn(f"render_timeouts.{cam}", f"{e} (the camera inside a body?)")
                continue
            if done is not None:
                step_count, img = done
                self._publish_image(cam, img, self._stamp(step_count * self.scene.dt))

    def _publish_image(self, cam: str, img: np.ndarray, stamp: Any) -> None:
        from sensor_msgs.msg import CameraInfo, Image

        frame = f"{cam}_optical_frame"
        msg = Image(height=img.shape[0], width=img.shape[1], encoding="rgb8", is_bigendian=0,
                    step=img.shape[1] * 3)
        msg.data = np.ascontiguousarray(img, dtype=np.uint8).tobytes()
        msg.header.stamp = stamp
        msg.header.frame_id = frame
        self._send(f"{cam}/image", msg)
        K = self.scene.cameras[cam].intrinsics()
        info = CameraInfo(width=int(K["width"]), height=int(K["height"]), distortion_model=K["distortion_model"])
        info.header = msg.header
        info.k = np.asarray(K["K"], dtype=float).reshape(-1).tolist()
        info.d = np.asarray(K["D"], dtype=float).reshape(-1).tolist()
        info.r = np.asarray(K["R"], dtype=float).reshape(-1).tolist()
        info.p = np.asarray(K["P"], dtype=float).reshape(-1).tolist()
        self._send(f"{cam}/info", info)

    def _publish_people(self, stamp: Any) -> None:
        from geometry_msgs.msg import Pose, PoseArray

        msg = PoseArray()
        msg.header.stamp = stamp
        msg.header.frame_id = "world"
        for h in self.scene.head_positions():
            pose = Pose()
            pose.position.x, pose.position.y, pose.position.z = map(float, h)
            pose.orientation.w = 1.0
            msg.poses.append(pose)
        self._send("ground_truth_people", msg)

    def _publish_diagnostics(self, stamp: Any) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        s = self.stats
        j = self.scene.joints
        contact = self.scene.ft.contact if self.scene.ft is not None else None
        status = DiagnosticStatus(name="sim_bridge: cell", hardware_id="itasc_sim")
        faults = []
        if s["lockstep_timeouts"]:
            faults.append(f"{s['lockstep_timeouts']} lockstep timeouts")
        if s["rejected"]:
            faults.append(f"{s['rejected']} rejected commands")
        status.level = DiagnosticStatus.WARN if faults else DiagnosticStatus.OK
        status.message = "; ".join(faults) or "running"
        kv = {
            "sim_time": f"{self.scene.time:.3f}",
            "real_time_factor": f"{s['rtf']:.3f}",
            "step_time_ms": f"{1e3 * s['step_time']:.4f}",
            "commands_received": str(s["commands"]),
            "commands_rejected": str(s["rejected"]),
            "lockstep": str(bool(self.params["lockstep"])),
            "lockstep_timeouts": str(s["lockstep_timeouts"]),
            "watchdog_joints": str(int(np.count_nonzero(j.watchdog_active))),
            "contact": str(contact is not None),
            "penetration_m": f"{contact.penetration if contact is not None else 0.0:.6f}",
            "silent": ",".join(sorted(self._silent)),  # the sensors an outage silences now
        }
        for cam, worker in self.renderers.items():
            kv[f"frames_dropped.{cam}"] = str(worker.dropped)  # due while the last was still rendering
        kv.update(self.throttle.diagnostics())
        # publication rates over the last diagnostics period, in sim time
        t0, sent0 = self._sent_at_last_diag
        dt = self.scene.time - t0
        if dt > 0.0:
            for key in sorted(self._sent):
                kv[f"rate_hz.{key}"] = f"{(self._sent[key] - sent0.get(key, 0)) / dt:.1f}"
        self._sent_at_last_diag = (self.scene.time, dict(self._sent))
        status.values = [KeyValue(key=k, value=v) for k, v in kv.items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = stamp
        self._send("diagnostics", msg)

    def shutdown(self) -> int:
        """Stop the sim thread, say how the run ended, let the last messages reach every subscriber (unless
        interrupted) and close the cell; returns the exit status: 1 when the simulation failed, else 0."""
        from rclpy.executors import ExternalShutdownException

        # the sim thread sets `done` when its run ends; anything else that stops the spinning is an interrupt
        interrupted = not self.done.is_set() or not self.context.ok()
        self.done.set()
        if self._sim is not None:
            self._sim.join(timeout=5.0)
        code = 0
        try:
            if self.failed is not None and not interrupted:
                self.log.error(f"simulation failed: {self.failed!r}")
                code = 1
            elif interrupted:
                # the context is already shut down: /rosout is gone
                print(f"[sim_bridge] stopped at sim time {self.scene.time:.3f} s (interrupted)", file=sys.stderr)
            else:
                self.log.info(f"stopped at sim time {self.scene.time:.3f} s")
            # let the last messages (and latched topics) reach every subscriber before the node goes
            if not interrupted:
                for _ in range(5):
                    self.executor.spin_once(timeout_sec=0.01)
                from itasc_core.bag.ros_shell import wait_for_acks

                if not wait_for_acks(self.pub.values(), 1.0):
                    self.log.warning("not every subscriber acknowledged the last messages within 1 s")
        except (KeyboardInterrupt, ExternalShutdownException):
            pass  # Ctrl-C while finishing (a launcher stopping the run as its duration ends): nothing is lost
        finally:
            for worker in self.renderers.values():
                worker.close()
            self.scene.close()
        return code


def real_time_pace(wall0: float, sim0: float, sim_time: float, rtf: float, now: float, max_lag: float
                   ) -> tuple[float, float, float]:
    """How long the sim loop sleeps to keep ``rtf`` (sim seconds per wall second from ``(wall0, sim0)``),
    and the reference it keeps: behind by more than ``max_lag`` wall seconds it gives the lag up and runs on
    from ``now`` (returns 0 and the new reference) instead of sprinting to catch up.

    A sprint steps the physics several periods per control period of wall time while the commands wait
    for the executor: on a loaded 2-core machine the sim applied a command in 25 % of its control periods,
    with gaps of 40-130 ms of sim time (0.5 s allowed before), and the drives' watchdog (0.1 s) braked the
    arms while a person walked up to robot 1. A real cell's time does not sprint; running slower than real
    time keeps each command's interval as the controller meant it.
    """
    ahead = wall0 + (sim_time - sim0) / rtf - now
    if ahead > 0.0:
        return ahead, wall0, sim0
    if ahead < -max_lag:
        return 0.0, now, sim_time
    return 0.0, wall0, sim0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``itasc-sim-bridge`` / ``ros2 run itasc_sim_bridge sim_bridge``: run the cell.

    ``argv``: the command line without the program name (default
    ``sys.argv[1:]``). Returns the exit status: 0; 1 when the simulation
    failed; 2 for a bad option or a configuration the cell cannot start with.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    own, _ = split_ros_args(argv)
    try:
        opts = parse_own_args(own)
    except SystemExit as e:
        return exit_status(e)
    if opts["help"]:
        print(usage())
        return 0
    return run(lambda: _make_bridge(opts["duration"]), argv)


def _make_bridge(duration: float | None) -> SimBridge:
    """The cell (:func:`~itasc_core.nodes.shell.run` starts its sim thread once the parameters are checked);
    a configuration it cannot run raises ``SystemExit`` with why."""
    try:
        return SimBridge(duration)
    except (ValueError, FileNotFoundError, KeyError) as e:
        raise SystemExit(f"itasc-sim-bridge: configuration error: {e}") from None


if __name__ == "__main__":
    sys.exit(main())
