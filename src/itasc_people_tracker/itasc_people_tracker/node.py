"""ROS 2 node ``people_tracker``: /scan in, /people/* out (docs/design.md).

A thin shell around :class:`~itasc_people_tracker.tracker.PeopleTracker`: it
converts messages, declares parameters and publishes. Every output carries the
header stamp of the scan it was computed from, and the tracker's time is the
scan stamps' time (no wall clock), so replaying a bag gives the same tracks.

Frames: positions are in ``world``. ``/people/closest`` is a nav_msgs/Odometry
whose ``child_frame_id`` ``person_<id>`` is the person's frame, *oriented as
world* (docs/reference_task.md, loop b: ``o2b`` is oriented as the world frame), so
its twist (which Odometry expresses in the child frame) is the person's
velocity in world axes. Unknown pose/twist components (z, rotations) get a
variance of 1e6.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable

import numpy as np

from itasc_core.nodes.shell import COUNT, NON_NEGATIVE, POSITIVE, UNIT_INTERVAL

from .background import BackgroundConfig
from .person_count import CountConfig
from .tracker import PeopleTracker, TrackerConfig, TrackerOutput, regions_from_flat
from .vbc import VBCConfig

HELP = """\
People tracker on a 2D laser scanner (docs/reference_task.md): per-beam
probabilistic background subtraction, variational Bayesian clustering, JPDAF
(Kalman) or sample-based JPDAF (particles), discrete person-count estimator.

Subscribes: /scan (sensor_msgs/LaserScan), /people/reference_point (geometry_msgs/PointStamped, world),
            /robot_description (std_msgs/String, latched; unless the parameter gives the URDF),
            /joint_states (sensor_msgs/JointState): scan points on the robots' links are not persons
Publishes:  /people/poses (PoseArray), /people/closest (nav_msgs/Odometry), /people/markers
            (MarkerArray, ns 'tracks'), /diagnostics (DiagnosticArray, once per second of scan time)

"""

_UNKNOWN_VARIANCE = 1e6

#: every ROS parameter the node declares: name -> (default, unit, what it is); ``--help`` prints this table
#: and config/tracker.yaml lists every name (a test checks both)
PARAMETERS: dict[str, tuple[object, str, str]] = {
    # config/cell.yaml fixed_frames.laser_scanner
    "scanner_pose": ([1.0, -3.5, 0.30, math.pi / 2.0], "m, rad", "[x, y, z, yaw] of the scanner in world"),
    "scanner_frame": ("", "frame", "the scans' frame_id; a scan in another frame is refused ('': the first "
                      "scan's)"),
    "closest_to": ([0.0, 0.0], "m", "[x, y] in world the closest person is measured from until "
                   "/people/reference_point arrives"),
    "reference_timeout": (2.0, "s", "of scan time a /people/reference_point stays valid"),
    "method": ("jpdaf", "-", "'jpdaf' (a Kalman filter per person) or 'sjpdaf' (a particle filter per person)"),
    "n_particles": (TrackerConfig.n_particles, "particles", "per person with sjpdaf"),
    "background_threshold": (BackgroundConfig.threshold, "probability",
                             "a beam is foreground when P(environment) is below this"),
    "startup_scans": (BackgroundConfig.startup_scans, "scans", "length of the background's start-up phase"),
    "adaptation_time": (BackgroundConfig.adaptation_time, "s", "time constant of the background's slow "
                        "adaptation after start-up"),
    "process_noise": (TrackerConfig.process_noise, "m^2/s^3", "white-acceleration density of the "
                      "constant-velocity model"),
    "measurement_std": (TrackerConfig.measurement_std, "m", "noise of a person cluster's centre"),
    "detection_probability": (TrackerConfig.detection_probability, "probability", "P_D of a visible person"),
    "clutter_density": (TrackerConfig.clutter_density, "1/m^2", "false clusters per square metre per scan"),
    "max_coast": (TrackerConfig.max_coast, "s", "a confirmed track coasts this long unseen while occluded"),
    "stop_time": (TrackerConfig.stop_time, "s", "a track missed while visible may have stopped: its motion is "
                  "kept with probability exp(-dt / stop_time) per scan (0: always)"),
    "person_std": (VBCConfig.person_std, "m", "expected spread of one person's leg points (clustering prior)"),
    "isolation_radius": (TrackerConfig.isolation_radius, "m", "a foreground return with no other within this "
                         "is spurious, not a leg"),
    "robot_description": ("", "URDF", "the robots' URDF ('': the /robot_description topic); its collision "
                          "geometry at the /joint_states positions masks scan points on the robots"),
    "robot_mask_margin": (0.1, "m", "scan points this close to a link's surface are on the robot"),
    "ignore_regions": ([], "m", "[x, y, r, ...] world circles whose scan points are never persons ([]: none)"),
    "max_stamp_ahead": (0.5, "s", "a scan stamped further ahead of the node's clock is refused"),
}
#: the values the node's numbers may take (:func:`~itasc_core.nodes.shell.descriptor`; ints for integers)
BOUNDS: dict[str, tuple] = {
    "reference_timeout": NON_NEGATIVE, "n_particles": COUNT, "background_threshold": UNIT_INTERVAL,
    "startup_scans": (0, COUNT[1]), "adaptation_time": POSITIVE, "process_noise": NON_NEGATIVE,
    "measurement_std": POSITIVE, "detection_probability": UNIT_INTERVAL, "clutter_density": NON_NEGATIVE,
    "max_coast": NON_NEGATIVE, "stop_time": NON_NEGATIVE, "person_std": POSITIVE, "isolation_radius": NON_NEGATIVE,
    "robot_mask_margin": NON_NEGATIVE, "max_stamp_ahead": NON_NEGATIVE,
}
#: the parameters the node acts on while it runs (the others are read at start-up: a change is refused)
RUNTIME = ("scanner_pose", "closest_to", "ignore_regions", "background_threshold", "reference_timeout")


def parameter_help() -> str:
    """The ``--help`` table of :data:`PARAMETERS`: name, default, unit, meaning."""
    from itasc_core.nodes.shell import parameter_help as table

    return table(PARAMETERS, "ROS parameters (--ros-args -p NAME:=VALUE, or --params-file config/tracker.yaml):")


def tracker_config(
    get: Callable[[str], object], method: str, scanner_pose: tuple, regions: tuple
) -> TrackerConfig:
    """The tracker's configuration from the node's parameters: ``get(name)`` gives one of :data:`PARAMETERS`.

    method, scanner_pose ([x, y, z, yaw], m and rad) and regions (circles (x, y, r), m) come checked.
    """
    detection_probability = float(get("detection_probability"))
    return TrackerConfig(
        method=method,
        ignore_regions=regions,
        scanner_pose=scanner_pose,
        process_noise=float(get("process_noise")),
        measurement_std=float(get("measurement_std")),
        detection_probability=detection_probability,
        clutter_density=float(get("clutter_density")),
        max_coast=float(get("max_coast")),
        stop_time=float(get("stop_time")),
        isolation_radius=float(get("isolation_radius")),
        n_particles=int(get("n_particles")),
        background=BackgroundConfig(
            threshold=float(get("background_threshold")),
            startup_scans=int(get("startup_scans")),
            adaptation_time=float(get("adaptation_time")),
        ),
        clustering=VBCConfig(person_std=float(get("person_std"))),
        count=CountConfig(detection_probability=detection_probability),
    )


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``people_tracker``: run the node until Ctrl-C; ``argv`` default ``sys.argv[1:]``.

    Returns the exit status: 0, or 2 for an unknown option or parameters the
    tracker cannot start with (the message says what to fix).
    """
    from itasc_core.nodes.shell import run

    parser = argparse.ArgumentParser(
        prog="people_tracker", description=HELP, epilog=parameter_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    return run(_make_node, argv, parser)


def _make_node():
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import Point, PointStamped, Pose, PoseArray, Quaternion
    from nav_msgs.msg import Odometry
    from rcl_interfaces.msg import SetParametersResult
    from rclpy.node import Node
    from sensor_msgs.msg import JointState, LaserScan
    from std_msgs.msg import String
    from visualization_msgs.msg import Marker, MarkerArray

    from itasc_core.nodes.shell import OVERRIDABLE, Throttle, descriptor, qos, stamp_fault

    sensor_qos = qos("sensor")
    reliable_qos = qos("reliable")
    latched_qos = qos("latched")

    class PeopleTrackerNode(Node):
        def __init__(self) -> None:
            super().__init__("people_tracker")
            for name, (default, _, _) in PARAMETERS.items():
                # dynamic typing: an empty list (no regions) has no element type to infer a DOUBLE_ARRAY from
                self.declare_parameter(name, default, descriptor(runtime=name in RUNTIME,
                                                                 dynamic_typing=name == "ignore_regions",
                                                                 bounds=BOUNDS.get(name)))
            g = lambda name: self.get_parameter(name).value  # noqa: E731
            pose = self._pose(g("scanner_pose"))
            xy = self._xy(g("closest_to"))
            method = str(g("method"))
            if pose is None or xy is None or method not in ("jpdaf", "sjpdaf"):
                raise SystemExit(
                    "people_tracker: fix the parameters: scanner_pose = [x, y, z, yaw] (4 finite numbers), "
                    f"closest_to = [x, y] (2 finite numbers), method = 'jpdaf' or 'sjpdaf' (got {method!r})"
                )
            try:
                regions = regions_from_flat(_flat(g("ignore_regions")))
            except ValueError as e:
                raise SystemExit(f"people_tracker: fix the parameter {e}") from None
            self.robot_mask_margin = float(g("robot_mask_margin"))
            if not (math.isfinite(self.robot_mask_margin) and self.robot_mask_margin >= 0.0):
                raise SystemExit(
                    f"people_tracker: fix the parameter robot_mask_margin = {self.robot_mask_margin}: "
                    "a finite distance >= 0 m"
                )
            cfg = tracker_config(g, method, pose, regions)
            self.tracker = PeopleTracker(cfg)
            self.closest_to = xy
            self.reference: np.ndarray | None = None
            self.reference_scan_stamp = -math.inf
            self.reference_timeout = float(g("reference_timeout"))
            self.scanner_frame = str(g("scanner_frame") or "")
            self.max_stamp_ahead = float(g("max_stamp_ahead"))
            self.add_on_set_parameters_callback(self._on_parameters)

            # ROS 2's standard qos_overrides.<topic>.<publisher|subscription>.* parameters on the streams a
            # replay compares: e.g. a reliable /scan that must see every scan, or transient-local outputs a
            # recorder discovered late still receives; the live defaults stay as the contract has them
            overridable = OVERRIDABLE
            self.pub_poses = self.create_publisher(PoseArray, "/people/poses", reliable_qos,
                                                   qos_overriding_options=overridable)
            self.pub_closest = self.create_publisher(Odometry, "/people/closest", reliable_qos,
                                                     qos_overriding_options=overridable)
            self.pub_markers = self.create_publisher(MarkerArray, "/people/markers", reliable_qos)
            self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", reliable_qos)
            self.create_subscription(LaserScan, "/scan", self._on_scan, sensor_qos, qos_overriding_options=overridable)
            self.create_subscription(PointStamped, "/people/reference_point", self._on_reference, reliable_qos)
            # the robots' geometry: URDF once, joint positions as they come (only the latest matters)
            self.robot_mask = None
            self.joint_state: tuple[list[str], list[float]] | None = None
            self.create_subscription(JointState, "/joint_states", self._on_joint_states, sensor_qos)
            urdf = str(g("robot_description") or "")
            if urdf:
                self._set_urdf(urdf, "the robot_description parameter")
            else:
                self.create_subscription(String, "/robot_description", self._on_robot_description, latched_qos)

            self.last_scan_stamp = -math.inf
            self.diag_stamp: float | None = None
            self.diag_scans = 0
            self.diag_times: list[float] = []
            self.diag_warnings = 0
            self.total_warnings = 0
            self.total_scans = 0
            self.throttle = Throttle(self.get_logger(), period=2.0)
            self._ready = (
                f"people tracker ({cfg.method}) with the scanner at {list(cfg.scanner_pose)} in world, "
                f"ignoring scan points on the robots (margin {self.robot_mask_margin} m, URDF "
                f"{'from the parameter' if urdf else 'from /robot_description'}) and in {len(regions)} "
                f"circles {[list(c) for c in regions]}"
            )

        def start(self) -> None:
            """Called by the node shell once the parameters are checked."""
            self.get_logger().info(self._ready)

        # ---------------------------------------------------------------- parameters
        def _pose(self, v) -> tuple[float, float, float, float] | None:
            try:
                a = [float(x) for x in v]
            except (TypeError, ValueError):
                a = []
            if len(a) != 4 or not all(math.isfinite(x) for x in a):
                self.get_logger().warn(f"scanner_pose must be 4 finite numbers [x, y, z, yaw], got {v!r}")
                return None
            return (a[0], a[1], a[2], a[3])

        def _xy(self, v) -> np.ndarray | None:
            try:
                a = np.array([float(x) for x in v])
            except (TypeError, ValueError):
                a = np.zeros(0)
            if a.shape != (2,) or not np.all(np.isfinite(a)):
                self.get_logger().warn(f"closest_to must be 2 finite numbers [x, y], got {v!r}")
                return None
            return a

        def _on_parameters(self, params) -> SetParametersResult:
            for prm in params:
                if prm.name == "scanner_pose":
                    pose = self._pose(prm.value)
                    if pose is None:
                        return SetParametersResult(successful=False, reason="scanner_pose: 4 finite numbers")
                    self.tracker.set_scanner_pose(pose)
                elif prm.name == "closest_to":
                    xy = self._xy(prm.value)
                    if xy is None:
                        return SetParametersResult(successful=False, reason="closest_to: 2 finite numbers")
                    self.closest_to = xy
                elif prm.name == "ignore_regions":
                    try:
                        self.tracker.set_ignore_regions(regions_from_flat(_flat(prm.value)))
                    except ValueError as e:
                        self._warn(f"{e}; the previous regions stay", key="ignore_regions")
                        return SetParametersResult(successful=False, reason=str(e))
                elif prm.name == "background_threshold":
                    self.tracker.config.background.threshold = float(prm.value)
                elif prm.name == "reference_timeout":
                    self.reference_timeout = float(prm.value)
            return SetParametersResult(successful=True)

        def _warn(self, text: str, key: str | None = None) -> None:
            """Log ``text`` throttled per kind of problem, so one flood does not hide another.

            ``key``: the kind (default: the text before the first colon, spaces as underscores).
            """
            self.throttle.warn(key or text.split(":")[0].strip().replace(" ", "_"), text)

        # ---------------------------------------------------------------- inputs
        def _set_urdf(self, urdf: str, source: str) -> None:
            from .robot_mask import RobotMask

            try:
                mask = RobotMask(urdf, self.robot_mask_margin)
            except Exception as e:  # a bad URDF must not take the node down: no mask, say so
                self.throttle.error("robot_description", f"robot mask: cannot use the URDF from {source}: "
                                    f"{type(e).__name__}: {e}; scan points on the robots are not masked")
                return
            if mask.unsupported:
                self._warn(f"robot mask: links without a box, cylinder or sphere collision shape are not "
                           f"masked: {mask.unsupported}", key="robot_mask_geometry")
            self.robot_mask = mask
            if self.joint_state is not None:
                mask.set_joint_positions(*self.joint_state)
            self.tracker.set_robot_mask(mask)
            self.get_logger().info(f"robot mask: {len(mask.shapes)} collision shapes of {len(mask.joint_names)} "
                                   f"joints from {source}")

        def _on_robot_description(self, msg: String) -> None:
            self._set_urdf(msg.data, "/robot_description")

        def _on_joint_states(self, msg: JointState) -> None:
            names, positions = list(msg.name), list(msg.position)
            if len(positions) != len(names):
                self._warn(f"/joint_states: {len(names)} names but {len(positions)} positions: ignored",
                           key="joint_states_length")
                return
            bad = [f"{n} = {v}" for n, v in zip(names, positions, strict=True) if not math.isfinite(v)]
            if bad:
                self._warn(f"/joint_states: non-finite position {', '.join(bad[:3])}: ignored",
                           key="joint_states_nonfinite")
                return
            if len(set(names)) != len(names):
                self._warn(f"/joint_states: duplicate names {sorted({n for n in names if names.count(n) > 1})}: "
                           "ignored", key="joint_states_names")
                return
            if self.robot_mask is not None and not set(names) & set(self.robot_mask.joint_names):
                self._warn(f"/joint_states: none of {names[:3]}.. is a joint of the URDF: ignored, the robot "
                           "mask keeps the last known positions", key="joint_states_names")
                return
            self.joint_state = (names, positions)
            if self.robot_mask is not None:
                self.robot_mask.set_joint_positions(names, positions)

        def _on_reference(self, msg: PointStamped) -> None:
            if msg.header.frame_id not in ("", "world"):
                self.throttle.warn(
                    "reference_point_frame",
                    f"/people/reference_point must be in 'world', got '{msg.header.frame_id}': ignored",
                    period=5.0,
                )
                return
            xy = np.array([msg.point.x, msg.point.y])
            if not np.all(np.isfinite(xy)):
                self.throttle.warn("reference_point_not_finite", f"/people/reference_point x = {msg.point.x}, "
                                   f"y = {msg.point.y}: not finite, ignored", period=5.0)
                return
            self.reference = xy
            self.reference_scan_stamp = self.last_scan_stamp

        def _scan_fault(self, msg: LaserScan, stamp: float) -> tuple[str, str] | None:
            """``(key, text)`` when the scan is refused before the tracker sees it: in another frame than the
            scanner's, stamped ahead of the clock, a duplicate or older than the last one; else ``None``."""
            frame = msg.header.frame_id
            if not self.scanner_frame:
                self.scanner_frame = frame  # '': the first scan names the scanner's frame
            if frame != self.scanner_frame:
                return "scan_frame", f"/scan in frame '{frame}', the scanner's is '{self.scanner_frame}': ignored"
            last = self.last_scan_stamp if math.isfinite(self.last_scan_stamp) else None
            fault = stamp_fault(stamp, last, self.get_clock().now().nanoseconds * 1e-9, self.max_stamp_ahead)
            if fault is not None:
                return f"scan_{fault[0]}", f"/scan {fault[1]}: ignored"
            return None

        def _on_scan(self, msg: LaserScan) -> None:
            stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            fault = self._scan_fault(msg, stamp)
            if fault is not None:
                self._warn(fault[1], key=fault[0])
                self.total_warnings += 1
                self.diag_warnings += 1
                return
            # a reference older than this scan by up to reference_timeout; one "younger" came before the clock
            # went back (a restarted sim): no age of the new clock, closest_to until the next one
            ref_fresh = self.reference is not None and (
                not math.isfinite(self.reference_scan_stamp)
                or 0.0 <= stamp - self.reference_scan_stamp <= self.reference_timeout
            )
            self.tracker.set_reference(self.reference if ref_fresh else self.closest_to)
            try:
                out = self.tracker.step(
                    stamp,
                    np.asarray(msg.ranges, dtype=float),
                    msg.angle_min,
                    msg.angle_increment,
                    msg.range_min,
                    msg.range_max,
                    msg.angle_max,
                )
            except Exception as e:  # a bad scan must never take the node down
                self.throttle.error("scan_dropped", f"scan dropped: {type(e).__name__}: {e}")
                return
            self.total_scans += 1
            for w in out.warnings:
                self._warn(w)
            self.total_warnings += len(out.warnings)
            self.diag_warnings += len(out.warnings)
            if not out.processed:
                self._publish_markers(msg.header.stamp, out)  # removals after a reset still go out
                return
            self.last_scan_stamp = stamp
            self._publish(msg.header.stamp, out)
            self._diagnostics(msg.header.stamp, stamp, out)

        # ---------------------------------------------------------------- outputs
        def _publish(self, stamp: Time, out: TrackerOutput) -> None:
            pa = PoseArray()
            pa.header.stamp = stamp
            pa.header.frame_id = "world"
            for t in out.tracks:
                pose = Pose()
                pose.position = Point(x=float(t.position[0]), y=float(t.position[1]), z=0.0)
                pose.orientation = _heading(t.velocity)
                pa.poses.append(pose)
            self.pub_poses.publish(pa)
            if out.closest is not None:
                self.pub_closest.publish(_odometry(stamp, out.closest))
            self._publish_markers(stamp, out)

        def _publish_markers(self, stamp: Time, out: TrackerOutput) -> None:
            ma = MarkerArray()
            for tid in out.removed:
                m = Marker()
                m.header.stamp = stamp
                m.header.frame_id = "world"
                m.ns = "tracks"
                m.id = int(tid)
                m.action = Marker.DELETE
                ma.markers.append(m)
            for t in out.tracks:
                m = Marker()
                m.header.stamp = stamp
                m.header.frame_id = "world"
                m.ns = "tracks"
                m.id = int(t.track_id)
                m.type = Marker.CYLINDER
                m.action = Marker.ADD
                m.pose.position = Point(x=float(t.position[0]), y=float(t.position[1]), z=0.85)
                m.pose.orientation.w = 1.0
                m.scale.x = m.scale.y = 0.4
                m.scale.z = 1.7
                hue = (t.track_id * 0.618034) % 1.0
                m.color.r, m.color.g, m.color.b = _hue_rgb(hue)
                m.color.a = 0.7
                m.text = f"person_{t.track_id}"
                ma.markers.append(m)
            if ma.markers:
                self.pub_markers.publish(ma)

        def _diagnostics(self, stamp_msg: Time, stamp: float, out: TrackerOutput) -> None:
            self.diag_scans += 1
            self.diag_times.append(out.step_time)
            if self.diag_stamp is None or stamp < self.diag_stamp:
                # the first scan, or the clock went back (a restarted sim): a period starts here
                self.diag_stamp, self.diag_scans, self.diag_times = stamp, 1, [out.step_time]
            if stamp - self.diag_stamp < 1.0:
                return
            period = stamp - self.diag_stamp
            st = DiagnosticStatus()
            st.name = "people_tracker"
            st.hardware_id = "laser_scanner"
            if out.learning:
                st.level, st.message = DiagnosticStatus.OK, "learning the background"
            elif self.diag_warnings:
                st.level, st.message = DiagnosticStatus.WARN, f"{self.diag_warnings} input warnings in the last period"
            else:
                st.level, st.message = DiagnosticStatus.OK, f"{len(out.tracks)} persons tracked"
            times = np.array(self.diag_times) * 1e3
            values = {
                "method": self.tracker.config.method,
                "scan_rate_hz": f"{(self.diag_scans - 1) / period:.2f}" if period > 0 else "0",
                "step_time_median_ms": f"{np.median(times):.3f}",
                "step_time_max_ms": f"{np.max(times):.3f}",
                "confirmed_tracks": str(len(out.tracks)),
                "person_count": str(out.person_count),
                "foreground_beams": str(out.n_foreground),
                "clusters": str(len(out.clusters)),
                "robot_mask": "none" if self.robot_mask is None else (
                    "joints known" if self.robot_mask.known else "bases only (no /joint_states yet)"),
                "robot_points": str(out.stats.get("robot_points", 0)),
                "isolated_points": str(out.stats.get("isolated_points", 0)),
                "learning_background": str(out.learning),
                "warnings_total": str(self.total_warnings),
                "scans_total": str(self.total_scans),
                **self.throttle.diagnostics(),
            }
            st.values = [KeyValue(key=k, value=v) for k, v in values.items()]
            da = DiagnosticArray()
            da.header.stamp = stamp_msg
            da.status = [st]
            self.pub_diag.publish(da)
            self.diag_stamp = stamp
            self.diag_scans = 1
            self.diag_times = []
            self.diag_warnings = 0

    def _heading(v: np.ndarray) -> Quaternion:
        q = Quaternion()
        speed = float(np.hypot(v[0], v[1]))
        yaw = math.atan2(v[1], v[0]) if speed > 0.2 else 0.0
        q.z, q.w = math.sin(yaw / 2.0), math.cos(yaw / 2.0)
        return q

    def _odometry(stamp: Time, t) -> Odometry:
        od = Odometry()
        od.header.stamp = stamp
        od.header.frame_id = "world"
        od.child_frame_id = f"person_{t.track_id}"
        od.pose.pose.position = Point(x=float(t.position[0]), y=float(t.position[1]), z=0.0)
        od.pose.pose.orientation.w = 1.0
        od.twist.twist.linear.x = float(t.velocity[0])
        od.twist.twist.linear.y = float(t.velocity[1])
        od.pose.covariance = _cov6(t.position_covariance)
        od.twist.covariance = _cov6(t.velocity_covariance)
        return od

    return PeopleTrackerNode()


def _flat(value):
    """A parameter value for :func:`regions_from_flat`: unset (None) or '' means no regions."""
    return [] if value is None or value == "" else value


def _cov6(c2: np.ndarray) -> list[float]:
    """6x6 row-major covariance with the 2x2 block for x, y and 'unknown' elsewhere on the diagonal."""
    c = np.zeros((6, 6))
    c[np.diag_indices(6)] = _UNKNOWN_VARIANCE
    c[:2, :2] = c2
    return [float(v) for v in c.ravel()]


def _hue_rgb(h: float) -> tuple[float, float, float]:
    k = lambda n: (n + h * 6.0) % 6.0  # noqa: E731
    f = lambda n: 1.0 - max(0.0, min(k(n), 4.0 - k(n), 1.0))  # noqa: E731
    return f(5.0), f(3.0), f(1.0)


if __name__ == "__main__":
    sys.exit(main())
