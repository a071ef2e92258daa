"""``solver``: the iTASC controller and estimator of any registered task as a ROS 2 node.

A thin shell around a task's :class:`~itasc_core.runtime.TaskRuntime` (parameter ``task``): it subscribes
the joint states and the inputs the task declares, hands their messages to the runtime in stamp order,
keeps the robot's own safety rule (no motion on stale joint states), sets the drives' limits
(:class:`~itasc_core.control.drive_limits.DriveLimits`), runs
:meth:`Controller.step <itasc_core.controller.Controller.step>` and publishes the commands, the outputs,
their desired values, the uncertainty estimate and ``/diagnostics``. It knows nothing of any task.
"""

from __future__ import annotations

import argparse
import bisect
import math
import sys
import time
from array import array
from collections import deque
from importlib import import_module
from typing import Any

import numpy as np
from rclpy.node import Node

from itasc_core.control.drive_limits import DriveLimits
from itasc_core.nodes.shell import (
    COUNT,
    NON_NEGATIVE,
    OVERRIDABLE,
    POSITIVE,
    UNIT_INTERVAL,
    Throttle,
    clock_restarted,
    descriptor,
    qos,
    run,
    settle_heap,
    split_ros_args,
    stamp_fault,
    to_stamp,
)
from itasc_core.runtime import StepInputs, TaskRuntime, stamp_of
from itasc_core.supervision import JointStateWatchdog

USAGE = "solver [--help] [--ros-args -p task:=NAME ...]"

DESCRIPTION = """The iTASC solver node: runs the task named by the parameter `task` (a registered name, or
package.module:function; `itasc-task-info --list` lists them, `itasc-task-info TASK` shows a task's
inputs, outputs, phases, safety rules and parameters). Subscribes /joint_states and the task's inputs;
publishes /joint_velocity_controller/commands (or one topic per robot: command_topics), /itasc/outputs,
/itasc/desired, /itasc/uncertainty, /diagnostics and the task's own topics; service /itasc/enable
(SetBool) and the task's services. config/solver.yaml sets every parameter below."""

#: the node's own parameters: name -> (default, unit, meaning, read only); None: the task's value
PARAMETERS: dict[str, tuple[Any, str, str, bool]] = {
    "task": ("contour_following", "", "the task: a registered name or package.module:function", True),
    "task_config": ("", "path", "the task's settings file ('' = the task's own)", True),
    "robot_description": ("", "URDF", "the cell's model ('' = urdf_path, or the task's own cell)", True),
    "urdf_path": ("", "path", "a file with the cell's URDF", True),
    "joint_names": (None, "", "the joints in command order (default: the task's cell's)", True),
    "command_topics": ([""], "", "one topic per robot, each its share of joint_names ([''] = one topic)", True),
    "rate": (250.0, "Hz", "control steps per second, on the latest inputs", True),
    "step_on_joint_states": (False, "bool", "one step per /joint_states message instead (lockstep, replay)", True),
    "enabled": (True, "bool", "start moving (/itasc/enable switches it)", True),
    "start_phase": (None, "", "the task's first phase (default: the task's)", True),
    "joint_state_timeout_periods": (3.0, "periods", "older joint states zero the commands", True),
    "joint_limit_margin": (0.02, "rad", "the joints stay this far inside their position limits", False),
    "joint_limit_horizon": (0.2, "s", "a joint moves towards a limit only as fast as it stops within this",
                            False),
    "acceleration_limits": (None, "rad/s^2", "the drives' limits per joint in command order ([0] = none; "
                            "default: the task's cell's)", True),
    "acceleration_share": (0.7, "0..1", "share of those limits a command may change by per period", True),
    "lower_level_reach": (0.0, "0..1", "share of a period's reach the lower levels may add to the top's "
                          "motion (0 = off)", True),
    "solve_from": ("rest", "", "where the solve within the box starts: rest or present (the joints' velocity)",
                   True),
    "acceleration_box": (True, "bool", "the solve holds what the drives reach in one period", False),
    "max_rejections": (15, "readings", "rejections in a row after which an estimate starts over", False),
    "recover_measurements": (None, "", "the measurements that may re-open their estimate (default: the task's)",
                             False),
}
#: the values the node's numbers may take (:func:`~itasc_core.nodes.shell.descriptor`)
BOUNDS: dict[str, tuple] = {
    "rate": POSITIVE, "joint_state_timeout_periods": (1.0, math.inf), "joint_limit_margin": NON_NEGATIVE,
    "joint_limit_horizon": POSITIVE, "acceleration_share": (POSITIVE[0], 1.0), "lower_level_reach": UNIT_INTERVAL,
    "max_rejections": COUNT,
}


def help_text() -> str:
    """``--help``'s parameter list: the node's own (:data:`PARAMETERS`) and the default task's, each with its
    default and unit; the per-constraint ``weights.*``, ``gains.*``, ``desired.*`` and ``weights.loop_*``."""
    from itasc_core import tasks

    lines = ["parameters (name = default [unit]: meaning):"]
    for name, (default, unit, text, _) in PARAMETERS.items():
        shown = "(the task's)" if default is None else repr(default)
        lines.append(f"  {name} = {shown}{f' [{unit}]' if unit else ''}: {text}")
    task = str(PARAMETERS["task"][0])
    try:
        rt = tasks.load(task)
        lines.append(f"task {task}'s (other tasks: itasc-task-info TASK):")
        lines += [f"  {p.name} = {p.default!r}: {p.description}" for p in rt.parameters]
    except ValueError as e:
        lines.append(f"task {task}: {e}")
    lines.append("  weights.<constraint>, gains.<constraint>, desired.<constraint>: the task's constraints' "
                 "W_y, K_p and y_d; weights.loop_<loop>: a factor on a whole loop's constraints")
    return "\n".join(lines)


#: how far [s] a joint state's stamp may be ahead of the node's clock (clock steps, transport)
STAMP_AHEAD = 0.05


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    own, _ = split_ros_args(argv)
    # the parameter list loads the default task: only when it is asked for
    epilog = help_text() if {"-h", "--help"} & set(own) else None
    parser = argparse.ArgumentParser(prog="solver", usage=USAGE, description=DESCRIPTION, epilog=epilog,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    return run(SolverNode, argv, parser)


def message_type(name: str) -> type:
    """The ROS message (or service) class of ``name``, e.g. ``"sensor_msgs/msg/Range"``."""
    pkg, kind, cls = name.split("/")
    return getattr(import_module(f"{pkg}.{kind}"), cls)


class SolverNode(Node):
    """The solver node (see the module docstring); ``node_kwargs`` go to ``Node`` (e.g. a test's context)."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("solver", **node_kwargs)
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray
        from std_srvs.srv import SetBool

        self.throttle = Throttle(self.get_logger())
        g = self.get_parameter
        self._own("task")
        self._own("task_config")
        rt = self._load_runtime()
        for prm in rt.parameters:
            self._param(prm.name, prm.default, prm.read_only)
        urdf_default, joints_default = rt.default_cell()
        task_defaults = {"joint_names": list(joints_default), "start_phase": rt.start_phase,
                         "acceleration_limits": [float(a) for a in rt.acceleration_limits()] or [0.0]}
        for name in PARAMETERS:
            if name not in ("task", "task_config", "recover_measurements"):
                self._own(name, task_defaults.get(name))

        urdf = g("robot_description").value or ""
        if not urdf and g("urdf_path").value:
            try:
                with open(g("urdf_path").value, encoding="utf-8") as f:
                    urdf = f.read()
            except OSError as e:
                raise SystemExit(f"solver: urdf_path: {e}") from None
        self.joint_names = list(g("joint_names").value)
        self._cell = (urdf or urdf_default, list(joints_default))  # the model's URDF, the task's joint names
        self.period = 1.0 / float(g("rate").value)
        self.enabled = bool(g("enabled").value)
        self._js_index: np.ndarray | None = None
        self._js_names: tuple[str, ...] = ()
        self.step_times: deque[float] = deque(maxlen=2000)
        self.step_stamps: deque[float] = deque(maxlen=2000)
        try:
            self._build_task(rt)
        except ValueError as e:
            raise SystemExit(f"solver: {e}") from None
        self.add_on_set_parameters_callback(self._on_parameters)

        topics = [t for t in g("command_topics").value if t]
        if topics:
            if self.n % len(topics):
                raise SystemExit(f"solver: {len(topics)} command_topics do not split {self.n} joints evenly")
            k = self.n // len(topics)
            slices = [slice(i * k, (i + 1) * k) for i in range(len(topics))]
        else:
            topics, slices = ["/joint_velocity_controller/commands"], [slice(0, self.n)]
        self._Float64MultiArray = Float64MultiArray
        self._layouts: dict[tuple[str, ...], list] = {}
        self._cmd_pubs = [(self.create_publisher(Float64MultiArray, t, 10, qos_overriding_options=OVERRIDABLE), sl)
                          for t, sl in zip(topics, slices, strict=True)]
        self._pub_outputs = self.create_publisher(Float64MultiArray, "/itasc/outputs", 10)
        self._pub_desired = self.create_publisher(Float64MultiArray, "/itasc/desired", 10)
        self._pub_uncertainty = self.create_publisher(Float64MultiArray, "/itasc/uncertainty", 10)
        self._pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._task_pubs = {pb.topic: self.create_publisher(message_type(pb.msg_type), pb.topic, qos(pb.qos))
                           for pb in rt.publications}
        self._paths = PathMessages()  # the task's StampedPath publications, their unchanged poses reused

        # the step uses the latest joint state only: a queue would hand it the oldest of a burst (a sim that
        # catches up after rendering a camera frame, a stalled network), older than the clock by the burst,
        # and the watchdog would zero the commands for states that are there
        js = self.create_subscription(JointState, "/joint_states", self._on_joint_states, 1,
                                      qos_overriding_options=OVERRIDABLE)
        self._inputs = [self.create_subscription(
            message_type(inp.msg_type), inp.topic, self._queue_callback(inp.key, inp.order), qos(inp.qos),
            **({"qos_overriding_options": OVERRIDABLE} if inp.overridable else {})) for inp in rt.inputs]
        self.create_service(SetBool, "/itasc/enable", self._on_enable)
        for sv in rt.services:
            self.create_service(message_type(sv.srv_type), sv.name, self._service_callback(sv.name))
        self.step_on_js = bool(g("step_on_joint_states").value)
        if not self.step_on_js:
            self._inputs.append(js)  # stepping on a joint state is taking it
            self.create_timer(self.period, self._on_timer)
        self.create_timer(1.0, self._publish_slow)
        rt.start()

    def start(self) -> None:
        """Called by the node shell once the parameters are checked."""
        mode = "one step per /joint_states" if self.step_on_js else f"{1 / self.period:.0f} Hz"
        self.get_logger().info(
            f"solver ready: task {self.runtime.name}, {self.n} joints, {mode}, phase {self.ctl.phase}, "
            f"commands on {[pub.topic_name for pub, _ in self._cmd_pubs]}")

    # ------------------------------------------------------------------ the task's state
    def _param(self, name: str, value: Any, read_only: bool = False) -> Any:
        """The parameter ``name``, declared with the default ``value`` on first use (read at start-up only:
        ``read_only``); later calls (a task reset) read its present value."""
        if self.has_parameter(name):
            return self.get_parameter(name)
        return self.declare_parameter(name, value, descriptor(runtime=not read_only, bounds=BOUNDS.get(name)))

    def _own(self, name: str, default: Any = None) -> Any:
        """One of the node's own :data:`PARAMETERS` (``default``: the task's value instead of the table's)."""
        value, _, _, read_only = PARAMETERS[name]
        return self._param(name, value if default is None else default, read_only)

    def _load_runtime(self) -> TaskRuntime:
        """A new runtime of the task the parameters ``task`` and ``task_config`` name."""
        from itasc_core import tasks

        try:
            return tasks.load(self.get_parameter("task").value, self.get_parameter("task_config").value)
        except (ValueError, OSError) as e:
            raise SystemExit(f"solver: {e}") from None

    def _build_task(self, rt: TaskRuntime) -> None:
        """Build the whole state of the task ``rt`` (a new runtime) from the parameters' present values, as a
        freshly started solver has it: the runtime's parameters, the cell's model, the task and its
        controller (estimator, the start phase, the solver's warm starts), the drives' limits, the
        joint-state watchdog, the constraints' weights, gains and desired values, and the node's per-run
        state (no joint state yet, nothing queued, no command). The node's start and a cell restart
        (:meth:`_reset`) both build here; a parameter is declared on first use. ValueError says what
        does not build."""
        from itasc_core.model.robots import RobotScene

        g = self.get_parameter
        for prm in rt.parameters:
            rt.params[prm.name] = g(prm.name).value
        scene = _scene(RobotScene, self._cell[0], self.joint_names, self._cell[1])
        phase = g("start_phase").value or rt.start_phase
        if phase not in rt.phases:
            raise ValueError(f"start_phase {phase!r} is not a phase of task {rt.name!r} ({list(rt.phases)})")
        rt.host = self
        try:
            rt.build(scene, phase)
        except (ValueError, KeyError, OSError) as e:
            raise ValueError(f"task {rt.name!r}: {e}") from None
        self.runtime, self.task, self.ctl = rt, rt.task, rt.controller
        self.ctl.recover = {m for m in self._own("recover_measurements", sorted(self.ctl.recover) or [""]).value
                            if m}
        self.ctl.max_rejections = int(g("max_rejections").value)
        self.n = scene.n
        self.watchdog = JointStateWatchdog(self.period, float(g("joint_state_timeout_periods").value))
        self.drive = DriveLimits.from_parameters(scene, {name: g(name).value for name in DriveLimits.PARAMETERS},
                                                 self.period, self.watchdog.periods)
        self.ctl.drive_limits = self.drive

        # configured weights/gains/desired, changeable while running; effective = configured x loop x task
        loop_of_output = {o.name: o.loop for o in self.task.outputs}
        self._loop_of = {c.name: loop_of_output[c.output] for c in self.task.constraints}
        self.weights = {}
        for c in self.task.constraints:
            self.weights[c.name] = float(self._param(f"weights.{c.name}", float(c.weight)).value)
            self.task.set_gain(c.name, float(self._param(f"gains.{c.name}", float(c.gain)).value))
            if not callable(c.desired):
                self._set_desired(c.name, float(self._param(f"desired.{c.name}", float(c.desired)).value))
        self.loop_scale = {lp.name: float(self._param(f"weights.loop_{lp.name}", 1.0).value)
                           for lp in self.task.loops}
        self._output_names = tuple(o.name for o in self.task.outputs)
        self._uncertainty_names = tuple(self.task.uncertainty)

        self.q: np.ndarray | None = None
        self.qdot: np.ndarray | None = None
        self.q_stamp: float | None = None
        self._inbox: list = []
        self._last_command = np.zeros(scene.n)
        self.faults: list[str] = []
        self.last_result = None
        self.reweigh()

    def _reset(self, stamp: float) -> None:
        """The cell's clock went back to ``stamp`` [s] (a sim or cell started again): the task's state as a
        freshly started solver builds it for the new cell (:meth:`_build_task`, a new runtime), the node
        with its topics, services, parameters and ``/itasc/enable`` state kept. A task that no longer builds
        (its settings file changed since) ends the node."""
        self.throttle.warn("cell_restart", f"cell clock went back from {self.q_stamp:.3f} s to {stamp:.3f} s: "
                           "task reset", period=0.0)
        try:
            self._build_task(self._load_runtime())
        except ValueError as e:
            raise SystemExit(f"solver: task reset: {e}") from None
        settle_heap()  # the old task's objects go, the new one's are kept
        self.runtime.start()

    # ------------------------------------------------------------------ the runtime's host
    def publish(self, topic: str, msg: Any) -> None:
        from itasc_core.runtime import StampedPath

        value = self._paths.message(topic, msg) if isinstance(msg, StampedPath) else publication_message(msg)
        self._task_pubs[topic].publish(value)

    def warn(self, key: str, text: str) -> None:
        self.throttle.warn(key, text)

    def info(self, text: str) -> None:
        self.get_logger().info(text)

    def reweigh(self) -> None:
        """Effective weights: configured x loop scale (``weights.loop_<loop>``) x the task's supervision."""
        rt = self.runtime
        for name, w in self.weights.items():
            loop = self._loop_of.get(name)
            scale = self.loop_scale.get(loop, 1.0) if loop else 1.0
            self.task.set_weight(name, w * scale * rt.weight_scale(name))

    # ------------------------------------------------------------------ inputs
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_joint_states(self, msg) -> None:
        """Take a joint state: every name of ``joint_names`` present, finite positions (and velocities, if
        any), a stamp newer than the last and not ahead of the node's clock; anything else is refused,
        named and counted, and the commands go to zero once the last good one is stale. A stamp and a node's
        clock that both went back (:func:`~itasc_core.nodes.shell.clock_restarted`) are a restarted cell: the
        task is reset (:meth:`_reset`) and the joint state is the new cell's first."""
        names = tuple(msg.name)
        if names != self._js_names:
            self._js_names = names
            try:
                self._js_index = np.array([names.index(n) for n in self.joint_names])
            except ValueError:
                self._js_index = None
        if self._js_index is None:
            missing = [n for n in self.joint_names if n not in names]
            self.warn("js_names", f"/joint_states lacks joints {missing}: ignored (check joint_names)")
            return
        pos = np.asarray(msg.position, dtype=float)
        vel = np.asarray(msg.velocity, dtype=float)
        if len(pos) != len(names) or len(vel) not in (0, len(names)):
            self.warn("js_length", f"/joint_states with {len(pos)} positions and {len(vel)} velocities for "
                      f"{len(names)} names: ignored")
            return
        q = pos[self._js_index]
        qdot = vel[self._js_index] if len(vel) else None
        if not (np.isfinite(q).all() and (qdot is None or np.isfinite(qdot).all())):
            bad = [n for n, v in zip(self.joint_names, q, strict=True) if not math.isfinite(v)]
            if qdot is not None:
                bad += [f"{n} (velocity)" for n, v in zip(self.joint_names, qdot, strict=True)
                        if not math.isfinite(v)]
            self.warn("js_nonfinite", f"/joint_states: non-finite {', '.join(bad)}: ignored")
            return
        stamp, now = stamp_of(msg), self._now()
        if clock_restarted(stamp, self.q_stamp, now):
            self._reset(stamp)  # the cell started again: the task starts again, on this joint state
        # far back while the node's clock is not: one stale message, refused (the task's state is not for it)
        fault = stamp_fault(stamp, self.q_stamp, now, STAMP_AHEAD, restarts=False)
        if fault is not None:
            self.warn(f"js_{fault[0]}", f"/joint_states: {fault[1]}: ignored")
            return
        self.q, self.qdot, self.q_stamp = q, qdot, stamp
        # its age counts from when it arrived: a stamp ahead of the clock does not make it live longer
        self.watchdog.joint_state(min(stamp, now) if now > 0.0 else stamp)
        if self.step_on_js:
            self._take_pending()
            self._step(self.q_stamp)

    def _queue_callback(self, key: str, order: int):
        """The callback of input ``key``: only queued; :meth:`_drain` hands the queue to the runtime at the
        step, in stamp order, so the step's result does not depend on the order DDS delivered them (replay).

        The queue (``_inbox``, in stamp order) holds at most :data:`INBOX_DEPTH` messages of all inputs. One
        more drops one, counted on ``/diagnostics`` under its input (``warnings.<key>_dropped``) and logged
        at most once a second: stepping on joint states, the one stamped latest (the furthest from its step:
        a flood stamped ahead of the joint states, a publisher on another clock, must not push out the
        readings due now); on the timer, the oldest (as a keep-last reader does)."""
        def queue(msg) -> None:
            stamp = stamp_of(msg)
            inbox = self._inbox
            bisect.insort(inbox, (self._now() if stamp is None else stamp, order, key, msg), key=_stamp_key)
            if len(inbox) > INBOX_DEPTH:
                t, _, k, _ = inbox.pop() if self.step_on_js else inbox.pop(0)
                topic = next((inp.topic for inp in self.runtime.inputs if inp.key == k), k)
                self.warn(f"{k}_dropped", f"{topic}: {INBOX_DEPTH} messages already wait for their step: the "
                          f"{'latest' if self.step_on_js else 'oldest'} (stamp {t:.3f} s) dropped; a flood, or "
                          "stamps ahead of the joint states")
        return queue

    def _drain(self, t: float) -> list[tuple[str, float, Any]]:
        """The queued messages stamped before ``t`` (all of them when stepping on a timer), in stamp order."""
        if self.step_on_js:
            n = bisect.bisect_left(self._inbox, t, key=_stamp_key)
            ready, self._inbox = self._inbox[:n], self._inbox[n:]
        else:
            ready, self._inbox = self._inbox, []
        ready.sort(key=lambda x: (x[0], x[1]))  # equal stamps in the inputs' order
        return [(key, stamp, msg) for stamp, _, key, msg in ready]

    # ------------------------------------------------------------------ services and parameters
    def _on_enable(self, req, resp):
        self.enabled = bool(req.data)
        if not self.enabled:
            self._publish_commands(np.zeros(self.n))
        resp.success = True
        resp.message = "task enabled" if self.enabled else "task stopped: zero velocities"
        return resp

    def _service_callback(self, name: str):
        def serve(req, resp):
            self.runtime.q = self.q
            resp.success, resp.message = self.runtime.call(name, req)
            return resp
        return serve

    def _on_parameters(self, params):
        from rcl_interfaces.msg import SetParametersResult

        rt = self.runtime
        for prm in params:
            name, value = prm.name, prm.value
            if name in rt.params:
                error = rt.set_parameter(name, value)
                if error:
                    return SetParametersResult(successful=False, reason=f"{name}: {error}")
                continue
            if name == "acceleration_box":
                self.drive.box_enabled = bool(value)
            elif name == "joint_limit_margin":
                self.drive.margin = float(value)
            elif name == "joint_limit_horizon":
                self.drive.horizon = float(value)
            elif name == "max_rejections":
                self.ctl.max_rejections = int(value)
            elif name == "recover_measurements":
                self.ctl.recover = {m for m in value if m}
            kind, _, key = name.partition(".")
            if kind not in ("weights", "gains", "desired") or not key:
                continue
            try:
                v = float(value)
            except (TypeError, ValueError):
                return SetParametersResult(successful=False, reason=f"{name} must be a number")
            if not math.isfinite(v) or (kind != "desired" and v < 0.0):
                return SetParametersResult(successful=False, reason=f"{name} must be finite and >= 0")
            if kind == "weights" and key.startswith("loop_") and key[5:] in self.loop_scale:
                self.loop_scale[key[5:]] = v
            elif key not in self.weights:
                return SetParametersResult(successful=False, reason=f"{name}: no constraint {key!r}")
            elif kind == "weights":
                self.weights[key] = v
            elif kind == "gains":
                self.task.set_gain(key, v)
            else:
                self._set_desired(key, v)
        self.reweigh()
        return SetParametersResult(successful=True)

    def _set_desired(self, constraint: str, value: float) -> None:
        """``desired.<constraint>``: the runtime's if it applies it itself, else the task's desired value."""
        name = f"desired.{constraint}"
        if self.runtime.handles_parameter(name):
            self.runtime.set_parameter(name, value)
        else:
            self.task.set_desired(constraint, value)

    # ------------------------------------------------------------------ the control step
    def _on_timer(self) -> None:
        self._take_pending()
        self._step(self._now())

    def _take_pending(self) -> None:
        """Run the callbacks of every message already waiting on the inputs (rclpy's executor takes one per
        subscription each time it wakes; a node behind its rate would let the queues age)."""
        for sub in self._inputs:
            with sub.handle:
                while (taken := sub.handle.take_message(sub.msg_type, sub.raw)) is not None:
                    sub.callback(taken[0])

    def _step(self, now: float) -> None:
        t0 = time.perf_counter()
        if self.q is None:
            self._publish_commands(np.zeros(self.n))
            return
        rt = self.runtime
        step = StepInputs()
        rt.q = self.q
        rt.on_inputs(self._drain(self.q_stamp if self.step_on_js else now), step)
        stale = self.watchdog.fault(now)
        faults = ([("joint_states", stale)] if stale else []) + rt.supervise(now)
        self.faults = [text for _, text in faults]
        for key, text in faults:
            self.warn(key, text)
        if stale or not self.enabled:
            self._publish_commands(np.zeros(self.n))
            return
        t = self.q_stamp if self.step_on_js else now
        rt.before_step(t, step)
        qdot_now = self.qdot if self.qdot is not None else self._last_command
        # the drives reach around the present velocity for as long as this command will stand
        self.drive.prepare(self.q, qdot_now, t)
        res = self.ctl.step(t, self.q, step.readings, step.externals)
        if res.fault:
            self.warn("step_fault", f"control step: {res.fault}")
        for name in res.reopened:
            self.warn(f"reopen_{name}", f"{self.ctl.max_rejections} readings of {name} rejected in a row: the "
                      "estimate of the coordinates it measures starts over from its prior covariance")
        if res.box_fallback:
            self.warn("box_fallback", "the acceleration box left the top level no velocity, not even holding "
                      "still, and its least squares within the box failed: the top level alone solved within "
                      "the joint limits and blended in")
        rt.after_step(t, res)
        qdot = self.drive.command(res.qdot, res.solved)
        self._publish_commands(qdot)
        self._last_command = qdot
        self._publish_step(res, t)
        self.last_result = res
        self.step_times.append(time.perf_counter() - t0)
        self.step_stamps.append(time.monotonic())

    # ------------------------------------------------------------------ outputs
    def _publish_commands(self, qdot: np.ndarray) -> None:
        for pub, sl in self._cmd_pubs:
            pub.publish(self._Float64MultiArray(data=_doubles(qdot[sl])))

    def _array(self, labels: tuple[str, ...], values) -> Any:
        """A Float64MultiArray of ``values`` named ``labels`` (``layout.dim[0].label``, made once per names)."""
        layout = self._layouts.get(labels)
        if layout is None:
            from std_msgs.msg import MultiArrayDimension

            layout = self._layouts[labels] = [MultiArrayDimension(label=",".join(labels), size=len(labels),
                                                                  stride=len(labels))]
        msg = self._Float64MultiArray(data=_doubles(values))
        msg.layout.dim = layout
        return msg

    def _publish_step(self, res, t: float) -> None:
        y, yd = self.runtime.published_outputs(t, res)
        self._pub_outputs.publish(self._array(self._output_names, y))
        self._pub_desired.publish(self._array(self._output_names, yd))
        self._pub_uncertainty.publish(self._array(self._uncertainty_names, res.chi_u))

    def _publish_slow(self) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        now = self._now()
        task_values = self.runtime.periodic(now)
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
            "task": self.runtime.name, "phase": self.ctl.phase, "enabled": self.enabled,
            "step_time_median_us": float(np.median(times)), "step_time_max_us": float(np.max(times)),
            "rate_hz": len(recent),
            "active_constraints": ",".join(c.name for c in self.task.constraints if c.weight > 0),
            "active_inequalities": ",".join(active_ineq), "switched_off": ",".join(res.switched_off) if res else "",
            "faults": "; ".join(self.faults), "acceleration_fraction": round(self.drive.fraction, 4),
            "box_fallbacks": self.drive.fallbacks, "box_recoveries": self.drive.recoveries,
            **task_values,
            **self.throttle.diagnostics(),
        }
        sol = res.solve if res is not None else None
        if sol is not None:
            vals.update(task_scale=sol.scale, feasible=sol.feasible, saturated_joints=int(np.sum(sol.saturated)),
                        level_scale=np.round(np.asarray(sol.level_scale, dtype=float), 4).tolist(),
                        sigma_min=np.round(np.asarray(sol.sigma_min, dtype=float), 5).tolist(),
                        damping=np.round(np.asarray(sol.damping, dtype=float), 5).tolist(),
                        iterations=sol.iterations)
        st.values = [KeyValue(key=k, value=str(v)) for k, v in vals.items()]
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [st]
        self._pub_diag.publish(arr)

    def shutdown(self) -> None:
        """Leave the robot at rest: publish zero velocity and wait (at most ``SHUTDOWN_ACK_S``) until every
        reliable subscriber has it, since a writer destroyed first may take the last sample with it."""
        from rclpy.duration import Duration

        try:
            self._publish_commands(np.zeros(self.n))
            for pub, _ in self._cmd_pubs:
                pub.wait_for_all_acked(Duration(seconds=SHUTDOWN_ACK_S))
        except Exception:  # noqa: BLE001 - the context may already be gone at Ctrl-C
            pass


#: how long [s] the solver's shutdown waits for its subscribers to acknowledge the last, zero command
SHUTDOWN_ACK_S = 1.0


#: messages of all inputs that may wait for their step (:meth:`SolverNode._queue_callback`): seconds of the
#: paper's task's inputs (F/T 250, range 50, person 25, tangent 10 a second)
INBOX_DEPTH = 1000


def _stamp_key(item: tuple) -> float:
    """The stamp [s] of an ``_inbox`` entry ``(stamp, order, key, msg)``: the queue's sort key."""
    return item[0]


def _doubles(values) -> array:
    """``values`` as the ``array('d')`` a float64[] message field takes without converting each element."""
    out = array("d")
    out.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return out


def point_message(t: float, xyz: Any, frame: str = "world") -> Any:
    """A ``geometry_msgs/PointStamped`` at ``xyz`` [m] in ``frame``, stamped ``t`` [s] (e.g. the people
    tracker's ``/people/reference_point``)."""
    from geometry_msgs.msg import PointStamped

    msg = PointStamped()
    msg.header.stamp = to_stamp(t)
    msg.header.frame_id = frame
    msg.point.x, msg.point.y, msg.point.z = (float(v) for v in xyz)
    return msg


def publication_message(value: Any) -> Any:
    """The message of what a task runtime publishes (:meth:`itasc_core.runtime.Host.publish`): a ``bool`` as
    ``std_msgs/Bool``, a :class:`~itasc_core.runtime.StampedPoint` as ``geometry_msgs/PointStamped``, a
    :class:`~itasc_core.runtime.StampedPath` as ``nav_msgs/Path`` (each pose's x axis along its heading);
    anything else is taken as the message itself."""
    from itasc_core.runtime import StampedPath, StampedPoint

    if isinstance(value, bool):
        from std_msgs.msg import Bool

        return Bool(data=value)
    if isinstance(value, StampedPoint):
        return point_message(value.t, value.xyz, value.frame)
    if isinstance(value, StampedPath):
        return PathMessages().message("", value)
    return value


class PathMessages:
    """``nav_msgs/Path`` messages of :class:`~itasc_core.runtime.StampedPath` values, one path per topic.

    A pose whose ``(x, y, heading)`` and frame are those it had in the topic's last message is that
    message's pose again, stamped when it last changed; only the others are built or updated. A path that
    grows (the contour estimate: hundreds of points, a few new ones a second) then costs its new points,
    not its length, in the executor that also runs the control step. A message shares its poses with the
    topic's next one: publish it before asking for that.
    """

    def __init__(self) -> None:
        self._last: dict[str, tuple[str, list[tuple[float, float, float]], list[Any]]] = {}

    def message(self, topic: str, value: Any) -> Any:
        """The ``nav_msgs/Path`` of ``value`` (a StampedPath) published on ``topic``; each pose's x axis along
        its heading."""
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Path

        frame, values, poses = self._last.get(topic, ("", [], []))
        if frame != value.frame:
            values, poses = [], []
        path = Path()
        path.header.stamp = to_stamp(value.t)
        path.header.frame_id = value.frame
        new = list(value.poses)
        for i, v in enumerate(new):
            if i < len(values) and values[i] == v:
                continue
            if i < len(poses):
                ps = poses[i]
            else:
                ps = PoseStamped()
                ps.header.frame_id = value.frame
                poses.append(ps)
            x, y, heading = v
            ps.header.stamp = path.header.stamp
            ps.pose.position.x, ps.pose.position.y = float(x), float(y)
            ps.pose.orientation.z, ps.pose.orientation.w = math.sin(heading / 2), math.cos(heading / 2)
        del poses[len(new):]
        path.poses = list(poses)
        self._last[topic] = (value.frame, new, poses)
        return path


def _scene(RobotScene, urdf: str, joint_names: list[str], default: list[str]):
    """The model with joints in command order.

    A URDF whose joints carry the cell's own names (``joint_a1``..) is used as it is; the task's URDF (its
    own names ``default``) with other ``joint_names`` maps them by position, so a cell that renames joints
    needs only the parameter.
    """
    try:
        return RobotScene(urdf, joint_names)
    except ValueError:
        if len(joint_names) != len(default):
            raise SystemExit(f"solver: joint_names {joint_names} are not the model's joints ({default})") from None
        return RobotScene(urdf, default)


if __name__ == "__main__":
    sys.exit(main())
