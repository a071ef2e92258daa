"""A second task on another robot: a 7-DOF arm keeps a camera on a moving target at a minimum distance.

One loop ``t``: ``o1`` = the camera's optical frame on the arm's flange,
``o2`` = the world + the target's unknown position ``(x_t, y_t, z_t)``
(uncertainty coordinates, estimated from the camera's own 3D detections);
``chi_fII = (x, y, z, a, b, c)``: the target in the camera frame, then the
moving-axes XYZ angles of the world-aligned target frame (singular only when
the camera's x axis is vertical). Constraints: ``x = y = 0`` (target in the
image centre), ``z >= min_distance`` (inequality), and the 7 joints near a
nominal posture as secondary constraints.
"""

from __future__ import annotations

import numpy as np

from itasc_core.estimation.measurements import Measurement
from itasc_core.model import chains as ch
from itasc_core.model.constraints import Constraint, Output
from itasc_core.model.loop import Attachment, Loop
from itasc_core.model.robots import RobotScene
from itasc_core.model.task import Task

NOMINAL = np.array([0.0, 0.7, 0.0, -1.2, 0.0, 0.5, 0.0])
UNCERTAINTY = ["x_t", "y_t", "z_t"]
SCENE = {
    "robots": {"arm": {"urdf": "lbr7.urdf", "prefix": "arm_",
                       "base": {"xyz": [0.0, 0.0, 0.8], "rpy": [0.0, 0.0, 0.0]}}},
    # optical frame: z along the flange axis, x horizontal at the nominal posture
    "tools": {"camera": {"parent": "arm_tool0", "xyz": [0.0, 0.05, 0.03], "rpy": [0.0, 0.0, 1.5707963]}},
}


def _guess(scene: RobotScene, chi_u: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    rel = ch.invert(scene.pose("camera"))
    p = rel[:3, :3] @ chi_u + rel[:3, 3]
    return np.array([*p, *Rotation.from_matrix(rel[:3, :3]).as_euler("XYZ")])


def build(min_distance: float = 0.8, gain: float = 2.0, posture_gain: float = 0.5,
          noise: float = 0.01) -> Task:
    scene = RobotScene.from_config(SCENE)
    loop = Loop("t", Attachment("camera"), Attachment(None), ((), ("x", "y", "z", "a", "b", "c"), ()),
                path=[ch.T("x", "x"), ch.T("y", "y"), ch.T("z", "z"), *ch.euler("XYZ", ("a", "b", "c"))],
                o2_path=[ch.T("x", "x_t"), ch.T("y", "y_t"), ch.T("z", "z_t")], initial_guess=_guess,
                description="camera -> target (world position uncertain)")
    outputs = [Output(n, "t", n, unit="m") for n in ("x", "y", "z")]
    constraints = [Constraint("centre_x", "x", "eq", 0.0, gain), Constraint("centre_y", "y", "eq", 0.0, gain),
                   Constraint("min_distance", "z", "ge", min_distance, gain)]
    for i, jn in enumerate(scene.joint_names):
        outputs.append(Output(f"q{i + 1}", None, jn, unit="rad"))
        constraints.append(Constraint(f"posture{i + 1}", f"q{i + 1}", "eq", float(NOMINAL[i]), posture_gain,
                                      level=1))
    measurements = [Measurement(f"target_{n}", "feature", n, "t", variance=noise**2, unit="m")
                    for n in ("x", "y", "z")]
    return Task("camera_pointing", scene, [loop], list(UNCERTAINTY), outputs, constraints, measurements,
                description="7-DOF arm keeps a camera on a moving target at a minimum distance")
