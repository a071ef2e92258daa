"""The camera pointing task on a ROS graph: the people tracker's closest person in, the arm's commands out.

Written only against :class:`itasc_core.runtime.TaskRuntime`. Its one input is ``/people/closest``, an
external estimate of the person's position on the floor (``x_t``, ``y_t``) with its velocity and
covariance; it publishes the camera's position as ``/people/reference_point``, so the tracker's closest
person is the one closest to the camera. Without a person estimate for ``person_timeout`` the controller's
gate switches loop ``t``'s rows off and the arm holds its posture.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from itasc_core.controller import ExternalEstimate, StepResult
from itasc_core.description import cell
from itasc_core.model.robots import RobotScene
from itasc_core.runtime import REFERENCE_EVERY, Input, Publication, SafetyRule, StampedPoint, TaskRuntime
from itasc_core.tasks.camera_pointing.model import build, load_cell, load_config, make_controller


def person_estimate(msg: Any) -> ExternalEstimate | None:
    """``/people/closest`` (nav_msgs/Odometry in ``world``) as the estimate of ``x_t, y_t``; None for
    another frame."""
    if msg.header.frame_id not in ("world", ""):
        return None
    cp = np.asarray(msg.pose.covariance, dtype=float).reshape(6, 6)[:2, :2]
    cv = np.asarray(msg.twist.covariance, dtype=float).reshape(6, 6)[:2, :2]
    return ExternalEstimate(["x_t", "y_t"], np.array([msg.pose.pose.position.x, msg.pose.pose.position.y]),
                            np.array([msg.twist.twist.linear.x, msg.twist.twist.linear.y]), cp, cv)


class CameraPointingRuntime(TaskRuntime):
    """Camera pointing in the camera cell, as the solver node runs it (see the module docstring)."""

    name = "camera_pointing"
    description = "a 7-DOF arm keeps its camera on the closest person's head at a minimum distance"
    inputs = (Input("person", "/people/closest", "nav_msgs/msg/Odometry",
                    "external estimate of the closest person on the floor (x_t, y_t) with velocity and covariance",
                    qos="reliable", estimate=person_estimate),)
    publications = (Publication("/people/reference_point", "geometry_msgs/msg/PointStamped",
                                "the camera's position: the tracker's closest person is the one closest to it"),)
    safety = (
        SafetyRule("no_person", "no person estimate for person_timeout s", "loop t's rows off: the arm holds its "
                   "posture"),
        SafetyRule("min_distance", "always", "the head's depth in the camera frame stays >= min_distance "
                   "(an inequality among the primary constraints)"),
    )
    phases = ("run", "stop")
    start_phase = "run"

    def __init__(self, config_path: str | None = None) -> None:
        super().__init__(config_path)
        self.cfg = load_config(self.config_path)
        self.cell_cfg = load_cell(self.cfg)
        self._steps = 0

    def default_cell(self) -> tuple[str, list[str]]:
        return cell.build_cell_urdf(self.cell_cfg), cell.joint_names(self.cell_cfg)

    def acceleration_limits(self) -> list[float]:
        return [float(a) for a in self.cfg.get("acceleration_limits", [])]

    def build(self, scene: RobotScene, phase: str | None = None) -> None:
        self.task = build(self.cfg, self.cell_cfg, scene)
        self.controller = make_controller(self.task, phase=phase or self.start_phase)

    def after_step(self, t: float, result: StepResult) -> None:
        self._steps += 1
        if self._steps % REFERENCE_EVERY == 1:  # the tracker's closest person: the one closest to the camera
            camera = self.task.scene.pose(str(self.cfg["camera_frame"]))[:3, 3]
            self.host.publish("/people/reference_point", StampedPoint(t, tuple(float(v) for v in camera)))

def runtime(config_path: str | None = None) -> CameraPointingRuntime:
    """The registered entry of the camera pointing task (:mod:`itasc_core.tasks`)."""
    return CameraPointingRuntime(config_path)
