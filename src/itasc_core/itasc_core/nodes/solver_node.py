"""``solver``: the iTASC controller and estimator of the paper's task as a ROS 2 node.

A thin shell (shared/DESIGN.md section 2): messages become
:class:`~itasc_core.controller.Reading` / :class:`~itasc_core.controller.ExternalEstimate`,
:class:`~itasc_core.controller.Controller` does the step (EKF, derivation of
``A`` and ``B``, prioritised solve), :class:`~itasc_core.supervision.Supervisor`
decides the fallbacks, and the results are published. Contract: DESIGN.md
section 4 (topics, QoS, parameters ``robot_description`` / ``urdf_path``,
``joint_names``, ``command_topics``, ``weights.*``, ``gains.*``, ``desired.*``).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections import deque

import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSPolicyKind
from rclpy.qos_overriding_options import QoSOverridingOptions

from itasc_core.cli import split_ros_args
from itasc_core.controller import ExternalEstimate, Reading
from itasc_core.supervision import (
    CameraPriority,
    acceleration_box,
    command_interval,
    commanded_acceleration,
    drive_command,
    joint_velocity_bounds,
    lower_level_reach,
    share_of,
)

USAGE = """solver [--help] [--ros-args ...]

The iTASC solver node: contour following among people (shared/TASK.md).
Subscribes /joint_states, /ft_sensor/wrench, /laser_distance/range,
/people/closest, /contour/tangent; publishes /joint_velocity_controller/commands
(or one topic per robot: parameter command_topics), /people/reference_point,
/itasc/contact, /itasc/outputs, /itasc/desired, /itasc/uncertainty,
/itasc/contour_estimate, /diagnostics. Services /itasc/enable (SetBool),
/itasc/tare_ft (Trigger). Parameters: see config/solver.yaml.
"""


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    own, _ = split_ros_args(argv)
    parser = argparse.ArgumentParser(prog="solver", usage=USAGE, add_help=True)
    parser.parse_args(own)
    import rclpy
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=argv)
    node = None
    try:
        node = SolverNode()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # Ctrl-C while a message is being taken: rclpy's wait set is torn down under it (seen once at the
        # end of an experiment run); an error only while the context is still up
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.shutdown()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


class SolverNode(Node):
    def __init__(self, **node_kwargs) -> None:
        super().__init__("solver", **node_kwargs)  # e.g. context=: a test's own rclpy context
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PointStamped, Vector3Stamped, WrenchStamped
        from nav_msgs.msg import Odometry, Path
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState, Range
        from std_msgs.msg import Bool, Float64MultiArray
        from std_srvs.srv import SetBool, Trigger

        from itasc_core.description import cell
        from itasc_core.model.robots import RobotScene
        from itasc_core.supervision import Supervisor, SupervisorConfig
        from itasc_core.tasks import contour_following as cf

        self._cf = cf
        # best effort as the sensors offer it; a deep queue so that a stall of the process (a loaded machine, a
        # replay) delays readings instead of dropping them: every reading is drained in stamp order at the step
        sensor = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        from rcl_interfaces.msg import ParameterDescriptor

        p = self.declare_parameter
        # read once at start-up: a change while running would do nothing, so ROS refuses it (read_only)
        fixed = ParameterDescriptor(read_only=True, description="read at start-up")

        def ro(name, value):
            return p(name, value, fixed)

        cell_cfg = cell.load_cell_config()
        ro("robot_description", "")
        ro("urdf_path", "")
        ro("joint_names", cell.joint_names(cell_cfg))
        ro("command_topics", [""])
        ro("rate", 250.0)
        ro("step_on_joint_states", False)
        ro("enabled", True)
        ro("start_phase", "approach")
        p("stop_arc_length", 1.5)
        p("joint_limit_margin", 0.02)
        p("joint_limit_horizon", 0.2)
        # rad/s^2 per joint in command order (the drives' limits; the URDF has none): commands stay reachable
        ro("acceleration_limits", [4.0, 4.0, 4.0, 8.0, 8.0, 10.0, 3.0, 3.0, 3.0, 6.0, 6.0, 8.0])
        # share of those limits the commands use from one step to the next (see config/solver.yaml)
        ro("acceleration_share", 0.7)
        # share of one period's reach the levels below the top may add to the top level's own motion, 0: no
        # such bound (see config/solver.yaml)
        ro("lower_level_reach", 0.0)
        # camera pointing drops below the contact and the minimum distance while the primary level does not
        # fit the joint box, and comes back once it has been met in full for camera_demote_hold s
        # (_camera_priority)
        p("camera_demote_hold", 1.0)
        p("acceleration_box", True)  # the solver's joint box also holds what the drives reach in one period
        p("retreat_speed", 0.005)  # m/s: the contour task backs off at this rate above the force limit
        # a sensor whose every reading the innovation gate rejects this many times in a row means the
        # estimate, not the sensor, is off (e.g. locked by an early outlier): its coordinates start over
        p("max_rejections", 15)
        # only sensors whose coordinates no other reading can correct (the laser: loop d's plane); the force
        # readings are rejected for good reasons around contact changes
        p("recover_measurements", ["z6"])
        ro("joint_state_timeout_periods", 3.0)
        ro("ft_timeout", 0.1)
        ro("force_limit", 120.0)
        ro("person_predict", 1.0)
        ro("person_speed", 1.5)
        # the minimum distance is kept from the estimate plus this many standard deviations of it (at most 0.2 m):
        # the tracker sees legs, and its error must not eat into the safety distance
        p("person_sigma_margin", 2.0)
        # the frame whose horizontal distance to the person must stay >= the minimum distance too (robot 1's
        # flange): loop b constrains o1b (the workpiece frame, 0.12 m in front of it), so y7's bound grows by
        # what the person's direction needs (_o1b_bound). "" = o1b only
        ro("distance_frame", "robot1_tool0")
        p("probe_mass", float(cell_cfg["probe"]["mass"]))
        ro("task_config", "")
        p("use_vision", True)  # false: /contour/tangent is ignored (a cell without camera 2)
        p("vision_min_confidence", 0.3)
        ro("tare_on_start", True)  # zero the F/T bias from the first readings, before any contact
        g = self.get_parameter

        # values read in the control step, kept current by _on_parameters (get_parameter costs more per step)
        self._prm = {n: g(n).value for n in (
            "use_vision", "vision_min_confidence", "probe_mass", "person_sigma_margin", "joint_limit_horizon",
            "joint_limit_margin", "stop_arc_length", "max_rejections", "recover_measurements", "retreat_speed",
            "acceleration_box")}
        urdf = g("robot_description").value or ""
        if not urdf and g("urdf_path").value:
            with open(g("urdf_path").value, encoding="utf-8") as f:
                urdf = f.read()
        if not urdf:
            urdf = cell.build_cell_urdf(cell_cfg)
        self.joint_names = list(g("joint_names").value)
        scene = _scene(RobotScene, urdf, self.joint_names, cell.joint_names(cell_cfg))
        task_cfg = cf.load_config(g("task_config").value or None)
        self.task = cf.build(task_cfg, cell_cfg, scene)
        self.ctl = cf.make_controller(self.task, phase=g("start_phase").value)
        # the node supervises the person itself (predict, then fall back): no gate on z4
        self.ctl.gates = [gt for gt in self.ctl.gates if gt.measurement != "z4"]
        # the tracker's person is for its scan's time: carried to the step for as long as a silent tracker's is
        self.ctl.external_horizon = float(g("person_predict").value)
        self.params = self.task.params
        self.n = scene.n
        self.period = 1.0 / float(g("rate").value)
        self.sup = Supervisor(SupervisorConfig(
            control_period=self.period, joint_state_periods=float(g("joint_state_timeout_periods").value),
            ft_timeout=float(g("ft_timeout").value), force_limit=float(g("force_limit").value),
            person_predict=float(g("person_predict").value), person_speed=float(g("person_speed").value)),
            float(self.params["min_distance"]))

        # configured weights/gains/desired, changeable while running; effective = configured x supervision
        self.weights = {c.name: c.weight for c in self.task.constraints}
        for c in self.task.constraints:
            p(f"weights.{c.name}", float(c.weight))
            p(f"gains.{c.name}", float(c.gain))
            if not callable(c.desired):
                p(f"desired.{c.name}", float(c.desired))
        p("weights.loop_b", 1.0)
        p("weights.loop_c", 1.0)
        self.loop_scale = {"b": 1.0, "c": 1.0}
        for name in ("weights.loop_b", "weights.loop_c"):
            self.loop_scale[name[-1]] = float(g(name).value)
        for c in self.task.constraints:
            self.weights[c.name] = float(g(f"weights.{c.name}").value)
            self.task.set_gain(c.name, float(g(f"gains.{c.name}").value))
        self.add_on_set_parameters_callback(self._on_parameters)

        self.enabled = bool(g("enabled").value)
        self.q: np.ndarray | None = None
        self.qdot: np.ndarray | None = None
        # what the commands may change by per second: the box and the blend below (_step) both use it
        try:
            self.accel = commanded_acceleration(g("acceleration_limits").value, g("acceleration_share").value,
                                                scene.n)
            self._lower_reach = share_of("lower_level_reach", g("lower_level_reach").value, off=True)
        except ValueError as e:
            raise SystemExit(f"solver: {e}") from None
        self._person_id = ""
        self._person_margin = 0.0
        self._rejections: dict[str, int] = {}
        self._person_switched = False
        self.q_stamp: float | None = None
        self._js_index: np.ndarray | None = None
        self._js_names: tuple[str, ...] = ()
        self._inbox: list = []
        self._min_distance = float(self.params["min_distance"])
        self._distance_frame = str(g("distance_frame").value)
        self._i_person = np.array([self.task.uncertainty.index("x_p"), self.task.uncertainty.index("y_p")])
        if self._distance_frame:
            try:
                scene.frame_id(self._distance_frame)
            except KeyError:
                raise SystemExit(f"solver: distance_frame {self._distance_frame!r} is not a model frame") from None
        self.ft_bias = np.zeros(3)
        self._last_command = np.zeros(scene.n)
        self._last_step_t: float | None = None
        self._accel_fraction = 1.0
        self._box_fallbacks = 0  # steps solved without the acceleration box (see _step)
        self._box_recoveries = 0  # steps solved in the least-squares sense within it (see _step)
        self._tare_pending = bool(g("tare_on_start").value) and self.ctl.phase == cf.APPROACH
        self._last_force_ft: np.ndarray | None = None
        self.contact = False
        self.t_contact: float | None = None
        self.person_lost = False
        self.no_person = True  # until the tracker's first estimate: loops b and c off
        self._camera = CameraPriority(float(g("camera_demote_hold").value))
        self._apply_weights()
        self.contour_hold = False
        self._retreat = False
        self.faults: list[str] = []
        self.step_times: deque[float] = deque(maxlen=2000)
        self.step_stamps: deque[float] = deque(maxlen=2000)
        self.last_result = None
        self._warn_last: dict[str, float] = {}

        # ROS 2's standard qos_overrides.<topic>.<publisher|subscription>.* parameters on the command and
        # sensor streams, so a cell whose drivers need other QoS (or a replay that must lose nothing) sets them
        overridable = QoSOverridingOptions([QoSPolicyKind.RELIABILITY, QoSPolicyKind.DURABILITY,
                                               QoSPolicyKind.HISTORY, QoSPolicyKind.DEPTH])
        topics = [t for t in g("command_topics").value if t]
        self._cmd_pubs = []
        if topics:
            if self.n % len(topics):
                raise SystemExit(f"solver: {len(topics)} command_topics do not split {self.n} joints evenly")
            k = self.n // len(topics)
            self._cmd_pubs = [(self.create_publisher(Float64MultiArray, t, 10, qos_overriding_options=overridable),
                               slice(i * k, (i + 1) * k)) for i, t in enumerate(topics)]
        else:
            self._cmd_pubs = [(self.create_publisher(Float64MultiArray, "/joint_velocity_controller/commands", 10,
                                                     qos_overriding_options=overridable), slice(0, self.n))]
        self._Float64MultiArray = Float64MultiArray
        self._pub_outputs = self.create_publisher(Float64MultiArray, "/itasc/outputs", 10)
        self._pub_desired = self.create_publisher(Float64MultiArray, "/itasc/desired", 10)
        self._pub_uncertainty = self.create_publisher(Float64MultiArray, "/itasc/uncertainty", 10)
        self._pub_contact = self.create_publisher(Bool, "/itasc/contact", latched)
        self._pub_ref = self.create_publisher(PointStamped, "/people/reference_point", 10)
        self._pub_contour = self.create_publisher(Path, "/itasc/contour_estimate", 10)
        self._pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._msgs = {"Bool": Bool, "PointStamped": PointStamped, "Path": Path, "DiagnosticArray": DiagnosticArray}
        self._pub_contact.publish(Bool(data=False))

        # the step uses the latest joint state only: a queue would hand it the oldest of a burst (a sim that
        # catches up after rendering a camera frame, a stalled network), older than the clock by the burst,
        # and the watchdog would zero the commands for states that are there
        js = self.create_subscription(JointState, "/joint_states", self._on_joint_states, 1,
                                      qos_overriding_options=overridable)
        self._inputs = [
            self.create_subscription(WrenchStamped, "/ft_sensor/wrench", self._on_wrench, sensor,
                                     qos_overriding_options=overridable),
            self.create_subscription(Range, "/laser_distance/range", self._on_range, sensor,
                                     qos_overriding_options=overridable),
            self.create_subscription(Odometry, "/people/closest", self._on_person, 10),
            self.create_subscription(Vector3Stamped, "/contour/tangent", self._on_tangent, 10),
        ]
        self.create_service(SetBool, "/itasc/enable", self._on_enable)
        self.create_service(Trigger, "/itasc/tare_ft", self._on_tare)
        self.step_on_js = bool(g("step_on_joint_states").value)
        if not self.step_on_js:
            self._inputs.append(js)  # stepping on a joint state is taking it
            self.create_timer(self.period, self._on_timer)
        self.create_timer(1.0, self._publish_slow)
        mode = "one step per /joint_states" if self.step_on_js else f"{1 / self.period:.0f} Hz"
        self.get_logger().info(
            f"solver ready: {self.n} joints, {mode}, phase {self.ctl.phase}, "
            f"commands on {[pub.topic_name for pub, _ in self._cmd_pubs]}")

    # ------------------------------------------------------------------ helpers
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _warn(self, key: str, text: str, period: float = 2.0) -> None:
        """Throttled warning (wall clock, so a paused sim clock does not silence it)."""
        now = time.monotonic()
        if now - self._warn_last.get(key, -math.inf) >= period:
            self._warn_last[key] = now
            self.get_logger().warning(text)

    @staticmethod
    def _stamp(header) -> float:
        return header.stamp.sec + 1e-9 * header.stamp.nanosec

    # ------------------------------------------------------------------ inputs
    def _on_joint_states(self, msg) -> None:
        names = tuple(msg.name)
        if names != self._js_names:
            try:
                self._js_index = np.array([names.index(n) for n in self.joint_names])
            except ValueError:
                missing = [n for n in self.joint_names if n not in names]
                self._js_index = None
                self._warn("js_names", f"/joint_states lacks joints {missing}: check joint_names")
            self._js_names = names
        if self._js_index is None:
            return
        pos = np.asarray(msg.position, dtype=float)
        if len(pos) != len(names) or not np.isfinite(pos[self._js_index]).all():
            self._warn("js_bad", f"/joint_states with {len(pos)} positions for {len(names)} names or non-finite "
                       "values: ignored")
            return
        self.q = pos[self._js_index]
        vel = np.asarray(msg.velocity, dtype=float)
        self.qdot = vel[self._js_index] if len(vel) == len(names) and np.isfinite(vel).all() else None
        self.q_stamp = self._stamp(msg.header)
        self.sup.joint_state(self.q_stamp)
        if self.step_on_js:
            self._take_pending()
            self._step(self.q_stamp)

    # Sensor callbacks only check and queue; :meth:`_drain` turns the queue into readings at the step, in stamp
    # order, so the step's result does not depend on the order in which DDS delivered the messages (replay).
    _ORDER = {"ft": 0, "range": 1, "person": 2, "tangent": 3}

    def _queue(self, stamp: float, kind: str, payload) -> None:
        self._inbox.append((stamp, self._ORDER[kind], kind, payload))

    def _on_wrench(self, msg) -> None:
        f = np.array([msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z])
        if not np.isfinite(f).all():
            self._warn("ft_bad", "non-finite F/T reading: ignored")
            return
        self._queue(self._stamp(msg.header), "ft", f)

    def _on_range(self, msg) -> None:
        r = float(msg.range)
        if not math.isfinite(r) or r < msg.min_range or r > msg.max_range:
            return  # no reading: loop d's coordinates are held at 0 by the controller after its timeout
        self._queue(self._stamp(msg.header), "range", r)

    def _on_person(self, msg) -> None:
        pos = np.array([msg.pose.pose.position.x, msg.pose.pose.position.y])
        vel = np.array([msg.twist.twist.linear.x, msg.twist.twist.linear.y])
        if not (np.isfinite(pos).all() and np.isfinite(vel).all()):
            self._warn("person_bad", "non-finite /people/closest: ignored")
            return
        if msg.header.frame_id not in ("world", ""):
            self._warn("person_frame", f"/people/closest in frame {msg.header.frame_id!r}, expected 'world': ignored")
            return
        cp = np.asarray(msg.pose.covariance).reshape(6, 6)[:2, :2]
        cv = np.asarray(msg.twist.covariance).reshape(6, 6)[:2, :2]
        self._queue(self._stamp(msg.header), "person", (msg.child_frame_id, pos, vel, cp, cv))

    def _on_tangent(self, msg) -> None:
        angle, kappa, conf = msg.vector.x, msg.vector.y, msg.vector.z
        if not self._prm["use_vision"]:
            return
        min_conf = float(self._prm["vision_min_confidence"])
        if not (math.isfinite(angle) and math.isfinite(conf)) or conf < min_conf:
            return
        self._queue(self._stamp(msg.header), "tangent", (angle, kappa, conf))

    def _drain(self, t: float) -> tuple[list, list]:
        """Readings and external estimates from the queued messages stamped before ``t`` (all of them when
        stepping on a timer)."""
        if self.step_on_js:
            ready = [x for x in self._inbox if x[0] < t]
            self._inbox = [x for x in self._inbox if x[0] >= t]
        else:
            ready, self._inbox = self._inbox, []
        ready.sort(key=lambda x: (x[0], x[1]))
        readings, externals = [], []
        for stamp, _, kind, payload in ready:
            if kind == "ft":
                self._last_force_ft = payload
                if self._tare_pending and not any(x[2] == "ft" and x[0] > stamp for x in ready):
                    self._tare_pending = False  # from the latest reading before the first step: replayable
                    self._tare()
                R = self.task.scene.pose("ft_sensor")[:3, :3]
                contact = self._cf.contact_force(payload, R, float(self._prm["probe_mass"]),
                                                 self.ft_bias)
                # sliding along +s while following (y2 = speed > 0); held or approaching: no known direction
                sliding = (float(np.sign(self.task.constraint("y2").desired))
                           if self.ctl.phase == self._cf.CONTOUR and not self.contour_hold else 0.0)
                z1, z2 = self._cf.force_measurements(contact, float(self.params.get("friction", 0.0)), sliding)
                self.sup.ft(stamp, float(np.linalg.norm(contact)))
                readings.append(Reading("z1", z1, stamp=stamp))
                if z1 > float(self.params["approach"]["contact_force"]):
                    readings.append(Reading("z2", z2, stamp=stamp))  # the direction means nothing without contact
            elif kind == "range":
                readings.append(Reading("z6", payload, stamp=stamp))
            elif kind == "person":
                child, pos, vel, cp, cv = payload
                last = self.sup.last_person_position
                if child != self._person_id or (last is not None and np.linalg.norm(pos - last) > 0.5):
                    self._person_switched = bool(self._person_id)  # another person is now the closest one
                    self._person_id = child
                externals.append(ExternalEstimate(["x_p", "y_p"], pos, vel, cp, cv, stamp))
                self.sup.person(stamp, pos)
                sigma = math.sqrt(max(float(np.max(np.linalg.eigvalsh(0.5 * (cp + cp.T)))), 0.0))
                self._person_margin = min(float(self._prm["person_sigma_margin"]) * sigma, 0.2)
            elif kind == "tangent" and self.ctl.phase == self._cf.CONTOUR:
                angle, kappa, conf = payload
                sigma = float(self.params["noise"]["theta_camera"]) / max(conf, 0.1)
                z3 = self._cf.camera_theta(angle, self._cf.camera2_rotation(self.task.scene))
                readings.append(Reading("z3", z3, sigma**2, stamp))
                if math.isfinite(kappa):
                    self.task.contour.set_curvature(kappa)
        return readings, externals

    # ------------------------------------------------------------------ services and parameters
    def _on_enable(self, req, resp):
        self.enabled = bool(req.data)
        if not self.enabled:
            self._publish_commands(np.zeros(self.n))
        resp.success = True
        resp.message = "task enabled" if self.enabled else "task stopped: zero velocities"
        return resp

    def _on_tare(self, req, resp):
        if self._last_force_ft is None or self.q is None:
            resp.success = False
            resp.message = "no F/T reading or joint state yet"
            return resp
        self._tare()
        resp.success = True
        resp.message = f"F/T bias {np.round(self.ft_bias, 3).tolist()} N"
        return resp

    def _tare(self) -> None:
        """The bias is what remains of the reading after the probe's weight, with no contact."""
        self.task.scene.update(self.q)
        R = self.task.scene.pose("ft_sensor")[:3, :3]
        self.ft_bias = self._cf.contact_force(self._last_force_ft, R, float(self._prm["probe_mass"]))
        self.get_logger().info(f"F/T tared: bias {np.round(self.ft_bias, 3).tolist()} N")

    def _on_parameters(self, params):
        from rcl_interfaces.msg import SetParametersResult

        for prm in params:
            name, value = prm.name, prm.value
            if name in self._prm:
                self._prm[name] = value
            if name == "camera_demote_hold":
                self._camera.hold = float(value)
            kind, _, key = name.partition(".")
            if kind not in ("weights", "gains", "desired") or not key:
                continue
            try:
                v = float(value)
            except (TypeError, ValueError):
                return SetParametersResult(successful=False, reason=f"{name} must be a number")
            if not math.isfinite(v) or (kind != "desired" and v < 0.0):
                return SetParametersResult(successful=False, reason=f"{name} must be finite and >= 0")
            if kind == "weights" and key in ("loop_b", "loop_c"):
                self.loop_scale[key[-1]] = v
            elif key not in self.weights:
                return SetParametersResult(successful=False, reason=f"{name}: no constraint {key!r}")
            elif kind == "weights":
                self.weights[key] = v
            elif kind == "gains":
                self.task.set_gain(key, v)
            elif key == "y7":  # the minimum distance: the supervision adds its margins to it every step
                self._min_distance = self.sup.min_distance = v
            else:
                self.task.set_desired(key, v)
        self._apply_weights()
        return SetParametersResult(successful=True)

    def _apply_weights(self) -> None:
        """Effective weights: configured x loop scale x supervision (person lost: loop c off; no person
        estimate yet: loops b and c off)."""
        loop_of = {"y7": "b", "y8": "c", "y9": "c", "y10": "c"}
        for name, w in self.weights.items():
            loop = loop_of.get(name)
            scale = self.loop_scale.get(loop, 1.0) if loop else 1.0
            if loop is not None and (self.no_person or (loop == "c" and self.person_lost)):
                scale = 0.0
            self.task.set_weight(name, w * scale)

    # ------------------------------------------------------------------ the control step
    def _on_timer(self) -> None:
        self._take_pending()
        self._step(self._now())

    def _take_pending(self) -> None:
        """Run the callbacks of every message already waiting on the inputs.

        rclpy's executor takes one message per subscription each time it wakes. A node behind its rate (a
        loaded machine) took one F/T reading a step while 250 came each second: the queue aged until the
        F/T timeout held the contour task ("F/T sensor silent" in real-time runs on 2 cores) and the
        readings the EKF got were up to the queue's depth old. Here each step starts from all of them.
        """
        for sub in self._inputs:
            with sub.handle:
                while (taken := sub.handle.take_message(sub.msg_type, sub.raw)) is not None:
                    sub.callback(taken[0])

    def _step(self, now: float) -> None:
        t0 = time.perf_counter()
        if self.q is None:
            self._publish_commands(np.zeros(self.n))
            return
        readings, externals = self._drain(self.q_stamp if self.step_on_js else now)
        decision = self.sup.decide(now)
        self.faults = decision.faults
        for key, text in zip(decision.fault_keys, decision.faults, strict=True):
            self._warn(key, text)
        if decision.zero_commands or not self.enabled:
            self._publish_commands(np.zeros(self.n))
            return
        self._supervise(decision)
        scene = self.task.scene
        lo, hi = joint_velocity_bounds(
            self.q, scene.lower, scene.upper, scene.velocity_limit,
            float(self._prm["joint_limit_horizon"]),
            float(self._prm["joint_limit_margin"]))
        qdot_now = self.qdot if self.qdot is not None else self._last_command
        # the drives reach around the present velocity for as long as this command will stand
        t_now = self.q_stamp if self.step_on_js else now
        reach = command_interval(t_now, self._last_step_t, self.period, self.sup.config.joint_state_periods)
        self._last_step_t = t_now
        # where the acceleration box leaves the top level nothing (a late step: the drives are not where the
        # box assumed), the top level alone within the joint limits, blended in below
        if self._prm["acceleration_box"]:
            self.ctl.set_joint_limits(lo, hi, acceleration_box(lo, hi, qdot_now, self.accel, reach),
                                      lower_level_reach(self._lower_reach, self.accel, reach))
        else:
            self.ctl.set_joint_limits(lo, hi)
        if self._person_switched and externals:
            self._person_switched = False
            self._reclose_person(externals[-1])
        if self.person_lost and self.sup.last_person_position is not None:
            # loop b holds its distance from where the person was last seen (not a predicted drift)
            externals = [ExternalEstimate(["x_p", "y_p"], self.sup.last_person_position, np.zeros(2))]
        t = self.q_stamp if self.step_on_js else now
        res = self.ctl.step(t, self.q, readings, externals)
        if res.fault:
            self._warn("step_fault", f"control step: {res.fault}")
        self._recover_rejected(res.accepted)
        self._camera_priority(res, t)
        if not self.contact and res.phase == self._cf.CONTOUR:
            self.contact = True
            if self.t_contact is None:
                self.t_contact = t
            self._pub_contact.publish(self._msgs["Bool"](data=True))
            self.get_logger().info("contact established: contour following")
        elif self.contact and res.phase == self._cf.APPROACH:
            self.contact = False  # contact lost: back to the guarded approach; vision re-initialises at the next
            self._pub_contact.publish(self._msgs["Bool"](data=False))
            self.get_logger().warning("contact lost: guarded approach again")
        stop_at = float(self._prm["stop_arc_length"])
        if res.phase == self._cf.CONTOUR and self.task.contour.s_total >= stop_at:
            self.ctl.set_phase("stop")
            self.get_logger().info(f"end of the contour ({self.task.contour.s_total:.3f} m): stopping")
        if res.box_recovery:  # a person walking up, a late step: counted, not worth a warning
            self._box_recoveries += 1
        if res.box_fallback:
            self._box_fallbacks += 1
            self._warn("box_fallback", "the acceleration box left the contact no velocity, not even holding still, "
                       "and its least squares within the box failed: the top level alone solved within the joint "
                       "limits and blended in")
        qdot, self._accel_fraction = drive_command(res.qdot, self.ctl.limits_of(res), qdot_now, self.accel,
                                                   reach, lo, hi)
        self._publish_commands(qdot)
        self._last_command = qdot
        self._publish_step(res, t)
        self.last_result = res
        self.step_times.append(time.perf_counter() - t0)
        self.step_stamps.append(time.monotonic())

    def _camera_priority(self, res, t: float) -> None:
        """Camera pointing one level down while the primary level does not fit (:class:`CameraPriority`)."""
        sol = res.solve
        if sol is None:
            return
        may = not (self.person_lost or self.no_person) and any(
            self.task.constraint(n).weight > 0.0 for n in self._cf.CAMERA_ROWS)
        change = self._cf.apply_camera_priority(self._camera, self.task, self.ctl.solver, t, sol, may)
        if change:
            self._warn("camera_demoted", f"primary level scaled to {sol.scale:.2f}: camera pointing below the "
                       "contact and the minimum distance until it fits again")

    def _recover_rejected(self, accepted: dict[str, bool]) -> None:
        """Re-open the covariance of coordinates whose sensor the gate keeps rejecting."""
        limit = int(self._prm["max_rejections"])
        watched = set(self._prm["recover_measurements"])
        for name, ok in accepted.items():
            if name not in watched:
                continue
            n = 0 if ok else self._rejections.get(name, 0) + 1
            self._rejections[name] = n
            if n != limit:
                continue
            mm = self.ctl.measurements
            H = mm.H_u(mm.rows([name]))
            idx = np.flatnonzero(np.abs(H).max(axis=0) > 1e-9)
            if idx.size == 0:
                continue
            e = self.params["ekf"]
            ekf = self.ctl.ekf
            ekf.set_external(idx, ekf.chi_u[idx], ekf.chidot_u[idx], np.diag(np.asarray(e["P0_pos"])[idx]),
                             np.diag(np.asarray(e["P0_vel"])[idx]))
            self._warn(f"reopen_{name}", f"{limit} readings of {name} rejected in a row: the estimate of "
                       f"{[self.task.uncertainty[i] for i in idx]} starts over from its prior covariance")

    def _reclose_person(self, ext) -> None:
        """Another person became the closest: loops b and c jump, so close them anew from their guesses."""
        task = self.task
        self.ctl.ekf.set_external(list(ext.coordinates), ext.value, ext.velocity, ext.cov_pos, ext.cov_vel)
        task.scene.update(self.q)
        for name in ("b", "c"):
            lm = task.loop_model(name)
            try:
                task.reclose(name, lm.loop.initial_guess(task.scene, self.ctl.ekf.chi_u))
            except RuntimeError as e:
                self._warn("reclose", f"loop {name} did not close for the new closest person: {e}")
        self.ctl.solver.reset()

    def _supervise(self, decision) -> None:
        cf = self._cf
        hold = (decision.contour_hold, decision.retreat)
        if hold != (self.contour_hold, self._retreat):
            self.contour_hold, self._retreat = hold
            if self.contour_hold:
                self.task.constraint("y2").desired = 0.0
                self.task.constraint("y3").kind = "vel"
                # back off (less penetration) above the force limit; only stop without F/T
                self.task.constraint("y3").desired = (-float(self._prm["retreat_speed"])
                                                      if self._retreat else 0.0)
                self.task.refresh()
            else:
                self.ctl.phases.configure(self.ctl.phase if self.ctl.phase in (cf.APPROACH, cf.CONTOUR)
                                          else cf.CONTOUR)
        if decision.person_lost != self.person_lost or decision.no_person != self.no_person:
            was_lost = self.person_lost
            self.person_lost, self.no_person = decision.person_lost, decision.no_person
            self._apply_weights()
            if was_lost and not self.person_lost:
                self.get_logger().info("people tracker back: loops b and c as configured")
            elif not self.no_person and not self.person_lost:
                self.get_logger().info("first person estimate: loops b and c as configured")
        base = decision.min_distance if self.person_lost and decision.min_distance is not None else self._min_distance
        self.task.set_desired("y7", self._o1b_bound(base + self._person_margin))

    def _o1b_bound(self, distance: float) -> float:
        """The bound on ``y7`` (o1b's horizontal distance to the person) that keeps both o1b and
        ``distance_frame`` at least ``distance`` from the estimated person.

        With ``o`` the horizontal offset from the frame to o1b and ``u`` the unit direction from the person to
        o1b, the frame's distance at ``y7 = r`` is ``|r u - o|``; it equals ``distance`` at
        ``r = u.o + sqrt((u.o)^2 - |o|^2 + distance^2)``. A person behind the flange needs the whole offset
        more, one beside it (``u.o = 0``) none.
        """
        if not self._distance_frame:
            return distance
        scene = self.task.scene
        w = scene.pose("workpiece")[:2, 3]
        o = w - scene.pose(self._distance_frame)[:2, 3]
        person = (self.sup.last_person_position if self.person_lost and self.sup.last_person_position is not None
                  else self.ctl.ekf.x[self._i_person])
        v = w - person
        n = float(math.hypot(v[0], v[1]))
        if n < 1e-6:
            return distance + float(math.hypot(o[0], o[1]))
        uo = float(v @ o) / n
        r = uo + math.sqrt(max(uo * uo - float(o @ o) + distance * distance, 0.0))
        return max(distance, r)

    # ------------------------------------------------------------------ outputs
    def _publish_commands(self, qdot: np.ndarray) -> None:
        for pub, sl in self._cmd_pubs:
            pub.publish(self._Float64MultiArray(data=[float(v) for v in qdot[sl]]))

    def _array(self, labels, values):
        from std_msgs.msg import MultiArrayDimension

        msg = self._Float64MultiArray()
        msg.layout.dim = [MultiArrayDimension(label=",".join(labels), size=len(values), stride=len(values))]
        msg.data = [float(v) for v in values]
        return msg

    def _publish_step(self, res, t: float) -> None:
        names = [o.name for o in self.task.outputs]
        y = np.array(res.outputs, dtype=float)
        yd = np.array(res.desired, dtype=float)
        # y2 = s lives at velocity level: publish the arc length done and the desired one (Fig. 8)
        i2 = names.index("y2")
        y[i2] = self.task.contour.s_total
        yd[i2] = 0.0 if self.t_contact is None else float(self.params["speed"]) * (t - self.t_contact)
        self._pub_outputs.publish(self._array(names, y))
        self._pub_desired.publish(self._array(names, yd))
        self._pub_uncertainty.publish(self._array(self.task.uncertainty, res.chi_u))
        if len(self.step_stamps) % 25 == 0:
            ref = self._msgs["PointStamped"]()
            ref.header.stamp = _to_stamp(t)
            ref.header.frame_id = "world"
            p = self.task.scene.pose("workpiece")[:3, 3]
            ref.point.x, ref.point.y, ref.point.z = (float(v) for v in p)
            self._pub_ref.publish(ref)

    def _publish_slow(self) -> None:
        from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
        from geometry_msgs.msg import PoseStamped

        now = self._now()
        path = self._msgs["Path"]()
        path.header.stamp = _to_stamp(now)
        path.header.frame_id = "workpiece"
        for _, x, y, angle in self.task.contour.path:
            ps = PoseStamped()
            ps.header = path.header
            ps.pose.position.x, ps.pose.position.y = x, y
            # x along the estimated tangent: a viewer draws the path's heading, the report its curvature
            ps.pose.orientation.z, ps.pose.orientation.w = math.sin(angle / 2), math.cos(angle / 2)
            path.poses.append(ps)
        self._pub_contour.publish(path)
        st = DiagnosticStatus(name="itasc/solver", hardware_id="itasc")
        times = np.array(self.step_times) * 1e6 if self.step_times else np.array([np.nan])
        recent = [s for s in self.step_stamps if time.monotonic() - s < 1.0]
        res = self.last_result
        active_ineq = []
        if res is not None and res.active:
            levels = sorted({c.level for c in self.task.constraints})
            for level, lv_active in zip(levels, res.active, strict=False):
                members = [c for c in self.task.constraints if c.level == level]
                active_ineq += [c.name for a, c in zip(lv_active, members, strict=False) if a]
        st.level = DiagnosticStatus.WARN if self.faults else DiagnosticStatus.OK
        st.message = "; ".join(self.faults) if self.faults else f"phase {self.ctl.phase}"
        vals = {
            "phase": self.ctl.phase, "enabled": self.enabled, "step_time_median_us": float(np.median(times)),
            "step_time_max_us": float(np.max(times)), "rate_hz": len(recent),
            "active_constraints": ",".join(c.name for c in self.task.constraints if c.weight > 0),
            "active_inequalities": ",".join(active_ineq), "switched_off": ",".join(res.switched_off) if res else "",
            "arc_length_m": self.task.contour.s_total, "faults": "; ".join(self.faults),
            "acceleration_fraction": round(self._accel_fraction, 4), "box_fallbacks": self._box_fallbacks,
            "box_recoveries": self._box_recoveries,
            "camera_demoted": self._camera.demoted,
        }
        sol = res.solve if res is not None else None
        if sol is not None:
            vals.update(task_scale=sol.scale, feasible=sol.feasible, saturated_joints=int(np.sum(sol.saturated)),
                        level_scale=np.round(np.asarray(sol.level_scale, dtype=float), 4).tolist(),
                        sigma_min=np.round(np.asarray(sol.sigma_min, dtype=float), 5).tolist(),
                        damping=np.round(np.asarray(sol.damping, dtype=float), 5).tolist(),
                        iterations=sol.iterations)
        st.values = [KeyValue(key=k, value=str(v)) for k, v in vals.items()]
        arr = self._msgs["DiagnosticArray"]()
        arr.header.stamp = _to_stamp(now)
        arr.status = [st]
        self._pub_diag.publish(arr)

    def shutdown(self) -> None:
        """Leave the robot at rest."""
        try:
            self._publish_commands(np.zeros(self.n))
        except Exception:  # noqa: BLE001 - the context may already be gone at Ctrl-C
            pass


def _to_stamp(t: float):
    from builtin_interfaces.msg import Time

    sec = math.floor(t)
    return Time(sec=int(sec), nanosec=int(round((t - sec) * 1e9)) % 1_000_000_000)


def _scene(RobotScene, urdf: str, joint_names: list[str], contract: list[str]):
    """The model with joints in command order.

    A URDF whose joints carry the cell's own names (``joint_a1``..) is used as
    it is; the project's URDF (contract names) with other ``joint_names`` maps
    them by position, so a cell that renames joints needs only the parameter.
    """
    try:
        return RobotScene(urdf, joint_names)
    except ValueError:
        if len(joint_names) != len(contract):
            raise
        return RobotScene(urdf, contract)


if __name__ == "__main__":
    sys.exit(main())
