"""A second task in a second cell: a 7-DOF arm keeps its camera on a walking person's head at a minimum distance.

The robot scene is the camera cell's description (``config/cells/camera_cell.yaml``, the one the
sim bridge simulates), the task's settings are ``config/task_camera_pointing.yaml``. One loop ``t``:

* ``o1`` = the camera's optical frame on the arm's flange (``camera_frame``, z along the optical axis);
* ``o2`` = the world frame moved to the person on the floor, ``Tx(x_t) Ty(y_t)``: uncertainty
  coordinates the people tracker's closest person (``/people/closest``) sets as an external
  estimate, as it does the paper's ``x_p, y_p``;
* ``chi_fII = (x, y, z, a, b, c)``: the head's position in the camera frame, then the moving-axes XYZ
  angles ``Rx(a) Ry(b) Rz(c)`` to a world-aligned frame at the head (singular only with the camera's
  x axis vertical, ``b = +-pi/2``), and a fixed ``Tz(-head_height)`` down to ``o2``:

      T_world_camera T(x, y, z) Rx(a) Ry(b) Rz(c) Tz(-h) = T(x_t, y_t, 0).

Constraints: ``x = y = 0`` (the head on the optical axis), ``z >= min_distance`` (inequality; the
head's depth, which is its distance while it is on the axis), and each joint near the cell's nominal
posture one level lower.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.spatial.transform import Rotation

from itasc_core.description import cell
from itasc_core.estimation.measurements import Measurement
from itasc_core.model import chains as ch
from itasc_core.model.chains import Fixed
from itasc_core.model.constraints import Constraint, Output
from itasc_core.model.loop import Attachment, Loop
from itasc_core.model.robots import RobotScene
from itasc_core.model.task import Task
from itasc_core.tasks.config import (
    NUMBER,
    NUMBER_OR_NUMBERS,
    TEXT,
    estimator_and_solver,
    joint_rows,
    load_task_config,
    per_joint,
)

if TYPE_CHECKING:
    from itasc_core.control.solver import PrioritySolver
    from itasc_core.controller import Controller

UNCERTAINTY = ["x_t", "y_t"]
LOOP_T = ((), ("x", "y", "z", "a", "b", "c"), ())
#: the rows that need a person estimate (switched off while there is none)
PERSON_CONSTRAINTS = ["centre_x", "centre_y", "min_distance"]
POSTURE_LEVEL = 1


class CameraPointingTask(Task):
    """:class:`~itasc_core.model.task.Task` plus the task's parameters (``config/task_camera_pointing.yaml``)."""

    params: dict


_ROWS = {"centre_x?": NUMBER, "centre_y?": NUMBER, "min_distance?": NUMBER}
#: what config/task_camera_pointing.yaml holds (:func:`itasc_core.tasks.config.check`)
SCHEMA = {
    "cell": TEXT, "camera_frame": TEXT, "head_height": NUMBER, "min_distance": NUMBER,
    "gains": {"centre_x": NUMBER, "centre_y": NUMBER, "min_distance": NUMBER, "posture": NUMBER},
    "max_feedback?": _ROWS, "max_rate?": _ROWS, "deceleration?": _ROWS,
    "weights": {"centre_x": NUMBER, "centre_y": NUMBER, "min_distance": NUMBER, "posture": NUMBER_OR_NUMBERS},
    "joint_weights?": NUMBER_OR_NUMBERS,
    "ekf": {"accel_noise": (2,), "P0_pos": (2,), "P0_vel": (2,), "gate": NUMBER},
    "person_timeout": NUMBER,
}


def load_config(path: str | Path | None = None) -> dict[str, Any]:
    """``config/task_camera_pointing.yaml`` (its ``camera_pointing`` section), checked against
    :data:`SCHEMA`; ValueError naming the file, the key and what is expected."""
    return load_task_config(path, "task_camera_pointing.yaml", "camera_pointing", SCHEMA)


def load_cell(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """The cell description the task's ``cell`` names (a path, or relative to ``config/``)."""
    path = Path(cfg["cell"])
    return cell.load_cell_config(path if path.is_absolute() else cell.find_config_dir() / path)


def _guess(camera_frame: str, head_height: float):
    """``chi_f`` closing loop ``t`` in closed form: the head's world-aligned frame seen from the camera."""
    def guess(scene: RobotScene, chi_u: np.ndarray) -> np.ndarray:
        head = np.eye(4)
        head[:3, 3] = (chi_u[0], chi_u[1], head_height)
        rel = ch.invert(scene.pose(camera_frame)) @ head
        return np.array([*rel[:3, 3], *Rotation.from_matrix(rel[:3, :3]).as_euler("XYZ")])
    return guess


def build(cfg: Mapping[str, Any] | None = None, cell_cfg: Mapping[str, Any] | None = None,
          scene: RobotScene | None = None) -> CameraPointingTask:
    """The camera pointing task on the nominal camera cell.

    Args:
        cfg: the task's settings (default: ``config/task_camera_pointing.yaml``).
        cell_cfg: the cell description (default: the one ``cfg["cell"]`` names).
        scene: the robot scene (default: ``RobotScene.from_cell(cell_cfg)``).
    """
    cfg = dict(load_config() if cfg is None else cfg)
    cell_cfg = load_cell(cfg) if cell_cfg is None else cell_cfg
    scene = RobotScene.from_cell(cell_cfg) if scene is None else scene
    camera = str(cfg["camera_frame"])
    head = float(cfg["head_height"])
    head_to_floor = np.eye(4)
    head_to_floor[2, 3] = -head
    loop = Loop("t", Attachment(camera), Attachment(None), LOOP_T,
                path=[ch.T("x", "x"), ch.T("y", "y"), ch.T("z", "z"), *ch.euler("XYZ", ("a", "b", "c")),
                      Fixed(head_to_floor)],
                o2_path=[ch.T("x", "x_t"), ch.T("y", "y_t")], initial_guess=_guess(camera, head),
                description="camera -> head of the closest person (on the floor at x_t, y_t)")
    g, w = cfg["gains"], cfg["weights"]
    clip, rate, decel = cfg.get("max_feedback") or {}, cfg.get("max_rate") or {}, cfg.get("deceleration") or {}
    outputs = [Output(n, "t", n, unit="m") for n in ("x", "y", "z")]
    rows = [("centre_x", "x", "eq", 0.0), ("centre_y", "y", "eq", 0.0),
            ("min_distance", "z", "ge", float(cfg["min_distance"]))]
    constraints = [Constraint(name, out, kind, desired, float(g[name]), float(w[name]), 0, clip.get(name),
                              rate.get(name), None if decel.get(name) is None else float(decel[name]))
                   for name, out, kind, desired in rows]
    posture = joint_rows(scene.joint_names, cell.nominal_posture(cell_cfg), g["posture"],
                         per_joint(w["posture"], scene.n, "weights.posture"), POSTURE_LEVEL, "q", "posture")
    outputs += posture[0]
    constraints += posture[1]
    measurements = [Measurement("person_x", "uncertainty", "x_t", unit="m", external=True),
                    Measurement("person_y", "uncertainty", "y_t", unit="m", external=True)]
    task = CameraPointingTask("camera_pointing", scene, [loop], list(UNCERTAINTY), outputs, constraints,
                              measurements,
                              description="7-DOF arm keeps a camera on a walking person's head at a minimum distance")
    task.params = cfg
    return task


def make_controller(task: CameraPointingTask, solver: PrioritySolver | None = None, phase: str = "run") -> Controller:
    """The controller of the camera pointing task: the estimator of ``x_t, y_t`` from the task's ``ekf``
    settings (constant velocity between the tracker's estimates) and a gate that switches loop ``t``'s
    rows off while no person estimate is younger than ``person_timeout`` [s]."""
    from itasc_core.controller import Controller, Gate

    p = task.params
    ekf, solver = estimator_and_solver(task, p, solver)
    return Controller(task, ekf, solver, gates=[Gate("person_x", PERSON_CONSTRAINTS, float(p["person_timeout"]))],
                      gate_probability=float(p["ekf"]["gate"]), phase=phase)
