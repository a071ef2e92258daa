"""What a task declares of its ROS interface, and the hooks the solver node calls at each control step.

A task is two things: its model (:class:`~itasc_core.model.task.Task`: loops, feature and uncertainty
coordinates, outputs, constraints, measurements) and its controller
(:class:`~itasc_core.controller.Controller`: estimator, gates, holds, phases). A :class:`TaskRuntime` adds
what the solver node needs to run it on a ROS graph, and nothing in the node knows more of a task than this:

* :attr:`~TaskRuntime.inputs`: the topics it needs, their message types and what each message becomes (a
  measurement of a feature or uncertainty coordinate, an external estimate with covariance, a phase signal);
* :attr:`~TaskRuntime.publications` and :attr:`~TaskRuntime.services`: its extra topics and services;
* :attr:`~TaskRuntime.parameters`: its own node parameters (the node adds ``weights.*``, ``gains.*`` and
  ``desired.*`` for every constraint and ``weights.loop_<name>`` for every loop);
* :attr:`~TaskRuntime.phases` and :attr:`~TaskRuntime.safety`: its phases and the safety rules it enforces;
* the per-step hooks :meth:`~TaskRuntime.on_input`, :meth:`~TaskRuntime.supervise`,
  :meth:`~TaskRuntime.before_step`, :meth:`~TaskRuntime.after_step`, :meth:`~TaskRuntime.published_outputs`
  and :meth:`~TaskRuntime.periodic`.

Per control step the node (no ROS types reach the hooks but the messages themselves):

1. takes every message waiting on the inputs and hands them to :meth:`~TaskRuntime.on_input` in stamp
   order, which turns them into :class:`~itasc_core.controller.Reading` and
   :class:`~itasc_core.controller.ExternalEstimate` (:class:`StepInputs`);
2. checks its joint states (stale: zero commands) and asks :meth:`~TaskRuntime.supervise` for the task's
   faults;
3. calls :meth:`~TaskRuntime.before_step` (the task's safety rules reconfigure its constraints);
4. sets the drives' limits (:class:`~itasc_core.control.drive_limits.DriveLimits`) and runs
   :meth:`Controller.step <itasc_core.controller.Controller.step>`;
5. calls :meth:`~TaskRuntime.after_step` (phase changes), commands the drives and publishes
   ``/itasc/outputs`` (:meth:`~TaskRuntime.published_outputs`), ``/itasc/desired`` and
   ``/itasc/uncertainty``.

A task registers under a name (:mod:`itasc_core.tasks`) with a function that returns its runtime; the
simplest runtime is this base class with :class:`Input` converters and no hooks overridden.
This module imports no ROS: the node creates the subscriptions, publishers and services, and turns what a
runtime publishes (a ``bool``, :class:`StampedPoint`, :class:`StampedPath`) into messages.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from itasc_core.controller import Controller, ExternalEstimate, Reading, StepResult
from itasc_core.model.robots import RobotScene
from itasc_core.model.task import Task

#: QoS kinds an :class:`Input` or :class:`Publication` may name (:func:`itasc_core.nodes.shell.qos`)
QOS_KINDS = ("sensor", "sensor_queue", "reliable", "latched")


@dataclass(frozen=True)
class Input:
    """A topic the task needs and what its messages become.

    ``key`` names the input in :meth:`TaskRuntime.on_input`; ``msg_type`` is the ROS type name
    (``"sensor_msgs/msg/Range"``); ``becomes`` says in words what a message becomes. For the three common
    kinds the base runtime converts the message itself:

    * ``reading(msg) -> float | None``: a reading of the task measurement ``measurement`` (None: no reading);
    * ``estimate(msg) -> ExternalEstimate | None``: an external estimator's estimate of uncertainty
      coordinates, with covariance;
    * ``phase(msg) -> str | None``: the phase to switch to.

    ``order`` sorts messages of equal stamps (a replay must not depend on the order DDS delivers them).
    """

    key: str
    topic: str
    msg_type: str
    becomes: str
    qos: str = "sensor_queue"
    overridable: bool = False
    order: int = 0
    measurement: str = ""
    reading: Callable[[Any], float | None] | None = None
    estimate: Callable[[Any], ExternalEstimate | None] | None = None
    phase: Callable[[Any], str | None] | None = None

    def __post_init__(self) -> None:
        if self.qos not in QOS_KINDS:
            raise ValueError(f"input {self.key}: qos must be one of {QOS_KINDS}, got {self.qos!r}")
        if self.reading is not None and not self.measurement:
            raise ValueError(f"input {self.key}: a reading needs the name of its measurement")


@dataclass(frozen=True)
class Publication:
    """An extra topic the task publishes (besides the commands, ``/itasc/*`` and ``/diagnostics``)."""

    topic: str
    msg_type: str
    description: str
    qos: str = "reliable"


@dataclass(frozen=True)
class StampedPoint:
    """A point to publish as ``geometry_msgs/PointStamped``: ``xyz`` [m] in ``frame`` at ``t`` [s]."""

    t: float
    xyz: tuple[float, float, float]
    frame: str = "world"


@dataclass(frozen=True)
class StampedPath:
    """A path to publish as ``nav_msgs/Path``: ``poses`` rows ``(x [m], y [m], heading [rad])`` in ``frame``'s
    plane, at ``t`` [s]."""

    t: float
    frame: str
    poses: tuple[tuple[float, float, float], ...]


@dataclass(frozen=True)
class Service:
    """A service the task offers; its handler is :meth:`TaskRuntime.call`."""

    name: str
    srv_type: str
    description: str


@dataclass(frozen=True)
class Parameter:
    """A node parameter of the task: ``read_only`` ones are read at start-up and refused while running."""

    name: str
    default: Any
    description: str
    read_only: bool = False


@dataclass(frozen=True)
class SafetyRule:
    """One rule the task enforces: when ``condition`` holds, ``action`` (both in words, for users and docs)."""

    name: str
    condition: str
    action: str


@dataclass
class StepInputs:
    """What the messages of one step became: readings for the estimator and external estimates."""

    readings: list[Reading] = field(default_factory=list)
    externals: list[ExternalEstimate] = field(default_factory=list)


class Host(Protocol):
    """What the node offers a runtime: publishing its topics, logging, and re-weighting the constraints."""

    def publish(self, topic: str, msg: Any) -> None:
        """Publish ``msg`` on one of the runtime's :attr:`TaskRuntime.publications`: a plain value the node
        turns into the message (a ``bool`` for ``std_msgs/Bool``, :class:`StampedPoint`, :class:`StampedPath`),
        or a message the runtime built itself."""
        ...

    def warn(self, key: str, text: str) -> None:
        """A warning, throttled per ``key`` and counted on ``/diagnostics``."""
        ...

    def info(self, text: str) -> None:
        ...

    def reweigh(self) -> None:
        """Recompute the effective weights (configured x loop scale x :meth:`TaskRuntime.weight_scale`)."""
        ...


class _Quiet:
    """A host that publishes nowhere and says nothing (a runtime used without a node)."""

    def publish(self, topic: str, msg: Any) -> None:
        pass

    def warn(self, key: str, text: str) -> None:
        pass

    def info(self, text: str) -> None:
        pass

    def reweigh(self) -> None:
        pass


#: every how many control steps a task publishes the tracker's reference point (10 Hz at 250 Hz)
REFERENCE_EVERY = 25


def stamp_of(msg: Any) -> float | None:
    """``msg.header.stamp`` in seconds, or None for a message without a header."""
    header = getattr(msg, "header", None)
    if header is None:
        return None
    return header.stamp.sec + 1e-9 * header.stamp.nanosec


class TaskRuntime:
    """A task and its ROS interface, as the solver node runs it (see the module docstring).

    Subclasses set the class attributes that describe the interface and implement :meth:`build`; they
    override the hooks they need. ``config_path`` is the task's configuration file (the node's
    ``task_config`` parameter; None: the task's default).
    """

    name: str = ""
    description: str = ""
    inputs: Sequence[Input] = ()
    publications: Sequence[Publication] = ()
    services: Sequence[Service] = ()
    parameters: Sequence[Parameter] = ()
    safety: Sequence[SafetyRule] = ()
    #: the phases the task goes through, in order; ``"stop"`` commands zero velocities
    phases: Sequence[str] = ("run", "stop")
    start_phase: str = "run"

    def __init__(self, config_path: str | None = None) -> None:
        self.config_path = config_path or None
        self.task: Task | None = None
        self.controller: Controller | None = None
        self.host: Host = _Quiet()
        #: the node's parameter values (its own, declared in :attr:`parameters`), kept current by the node
        self.params: dict[str, Any] = {p.name: p.default for p in self.parameters}
        self._inputs = {i.key: i for i in self.inputs}
        #: the latest joint positions [rad] in command order, kept by the node (None before the first)
        self.q: np.ndarray | None = None

    # ------------------------------------------------------------------ model
    def default_cell(self) -> tuple[str, list[str]]:
        """The URDF (text) and the joint names, in command order, of the cell the task is written for."""
        raise NotImplementedError

    def acceleration_limits(self) -> list[float]:
        """The drives' acceleration limits [rad/s^2] of the task's own cell, in command order (empty: not
        known; the node's ``acceleration_limits`` parameter gives them)."""
        return []

    def build(self, scene: RobotScene, phase: str | None = None) -> None:
        """Build :attr:`task` and :attr:`controller` on ``scene`` (the cell's model, joints in command
        order), starting in ``phase`` (None: :attr:`start_phase`)."""
        raise NotImplementedError

    # ------------------------------------------------------------------ parameters and services
    def set_parameter(self, name: str, value: Any) -> str | None:
        """A parameter changed while running: return an error text to refuse it, None to take it. The base
        takes the runtime's own parameters into :attr:`params`."""
        if name in self.params:
            self.params[name] = value
        return None

    def handles_parameter(self, name: str) -> bool:
        """True if the runtime applies ``name`` itself (e.g. a ``desired.*`` it adds margins to every step)."""
        return False

    def call(self, service: str, request: Any) -> tuple[bool, str]:
        """Serve a request of one of :attr:`services`: ``(success, message)``."""
        return False, f"no service {service}"

    def start(self) -> None:
        """The node is up: publish what the task's topics start with (e.g. a latched state)."""

    # ------------------------------------------------------------------ the step
    def on_inputs(self, batch: Sequence[tuple[str, float, Any]], step: StepInputs) -> None:
        """The messages ``(key, stamp, msg)`` taken for one step, in stamp order: :meth:`on_input` each."""
        for key, stamp, msg in batch:
            self.on_input(key, stamp, msg, step)

    def on_input(self, key: str, stamp: float, msg: Any, step: StepInputs) -> None:
        """Turn one message of input ``key`` (stamped ``stamp`` s) into readings or estimates for this step.

        The base converts with the :class:`Input`'s ``reading``, ``estimate`` or ``phase``; a value that is
        not finite is refused with a warning naming the topic.
        """
        inp = self._inputs[key]
        if inp.reading is not None:
            value = inp.reading(msg)
            if value is None:
                return
            if not math.isfinite(value):
                self.host.warn(f"{key}_bad", f"{inp.topic}: non-finite reading {value!r} ignored")
                return
            step.readings.append(Reading(inp.measurement, float(value), stamp=stamp))
        elif inp.estimate is not None:
            est = inp.estimate(msg)
            if est is None:
                return
            if not _finite_estimate(est):
                self.host.warn(f"{key}_bad", f"{inp.topic}: non-finite estimate or covariance ignored")
                return
            if est.stamp is None:
                est.stamp = stamp
            step.externals.append(est)
        elif inp.phase is not None:
            phase = inp.phase(msg)
            if phase is None:
                return
            if phase not in self.phases:
                self.host.warn(f"{key}_bad", f"{inp.topic}: unknown phase {phase!r} (phases: {list(self.phases)})")
                return
            if phase != self.controller.phase:
                self.controller.set_phase(phase)
                self.host.info(f"phase {phase} ({inp.topic})")

    def supervise(self, now: float) -> list[tuple[str, str]]:
        """The task's faults at time ``now`` [s] (key, text); the base has none."""
        return []

    def before_step(self, t: float, step: StepInputs) -> None:
        """Just before the controller's step at ``t`` [s]: apply the task's safety rules (may change
        constraints, weights and ``step``'s estimates)."""

    def after_step(self, t: float, result: StepResult) -> None:
        """After the controller's step at ``t`` [s]: phase changes, the task's own publications."""

    def weight_scale(self, constraint: str) -> float:
        """The factor the task's supervision puts on ``constraint``'s configured weight (1: none)."""
        return 1.0

    def published_outputs(self, t: float, result: StepResult) -> tuple[np.ndarray, np.ndarray]:
        """The outputs and their desired values as published on ``/itasc/outputs`` and ``/itasc/desired``."""
        return np.asarray(result.outputs, dtype=float), np.asarray(result.desired, dtype=float)

    def periodic(self, t: float) -> dict[str, Any]:
        """Once a second: publish what the task publishes slowly; return its ``/diagnostics`` values."""
        return {}


def _finite_estimate(est: ExternalEstimate) -> bool:
    parts = [est.value, est.velocity, est.cov_pos, est.cov_vel]
    return all(p is None or bool(np.isfinite(np.asarray(p, dtype=float)).all()) for p in parts)


def describe(runtime: TaskRuntime) -> dict[str, Any]:
    """The runtime's interface as plain data (``itasc-task-info``): inputs, publications, services,
    parameters, phases and safety rules."""
    return {
        "inputs": [{"topic": i.topic, "type": i.msg_type, "becomes": i.becomes, "qos": i.qos}
                   for i in runtime.inputs],
        "publications": [{"topic": p.topic, "type": p.msg_type, "description": p.description, "qos": p.qos}
                         for p in runtime.publications],
        "services": [{"name": s.name, "type": s.srv_type, "description": s.description} for s in runtime.services],
        "parameters": [{"name": p.name, "default": p.default, "description": p.description,
                        "read_only": p.read_only} for p in runtime.parameters],
        "phases": list(runtime.phases),
        "start_phase": runtime.start_phase,
        "safety": [{"name": r.name, "condition": r.condition, "action": r.action} for r in runtime.safety],
    }

