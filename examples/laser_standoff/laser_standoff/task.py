"""Robot 2 holds its laser distance sensor at a standoff from the workpiece, beam normal to it, while robot 1
moves the workpiece through a posture trajectory. The front plane's pose relative to robot 1's flange is
uncertain (h, alpha, beta) and estimated from the laser's readings.

One loop ``d``: workpiece frame (on robot 1) -> plane uncertainty ``Tz(h) Rx(alpha) Ry(beta)`` -> laser
spot ``(x, y)`` in the plane -> beam direction ``Rz Rx Ry (gamma, a, b)`` -> along the beam ``Tz(d)`` ->
the laser frame on robot 2 (beam along its +z). Outputs: ``d`` (the standoff), ``a`` and ``b`` (the beam's
tilt from the plane's normal), the spot ``x, y``, and every joint.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from itasc_core.controller import Controller, Hold, make_ekf
from itasc_core.description import cell
from itasc_core.estimation.measurements import Measurement
from itasc_core.model import chains as ch
from itasc_core.model.constraints import Constraint, Output
from itasc_core.model.loop import Attachment, Loop
from itasc_core.model.robots import RobotScene
from itasc_core.model.task import Task
from itasc_core.runtime import Input, TaskRuntime

PLANE = ["h", "alpha", "beta"]
STANDOFF = 0.20  # m: the probe beside the laser stays clear of the plate
SPOT = (0.20, 0.0)  # m: where the beam lands in the plane, well inside the plate's outline
SWAY = (0.15, 0.15)  # rad: robot 1's joints 1 and 4 sway by this much ...
PERIOD = 20.0  # s ... with this period
FLIP = np.diag([1.0, -1.0, -1.0, 1.0])  # Rx(pi): the laser's beam (+z) points into the plane (-z)


def plane() -> list:
    """The plane uncertainty ``Tz(h) Rx(alpha) Ry(beta)``."""
    return [ch.T("z", "h"), ch.R("x", "alpha"), ch.R("y", "beta")]


def guess(scene: RobotScene, chi_u: np.ndarray) -> np.ndarray:
    """Loop d's feature coordinates in closed form from the frames' poses."""
    P = scene.pose("workpiece") @ ch.chain_pose(plane(), dict(zip(PLANE, chi_u, strict=True)))
    rel = ch.invert(P) @ scene.pose("laser_distance") @ FLIP
    R, p = rel[:3, :3], rel[:3, 3]
    d = p[2] / R[2, 2]
    return np.array([p[0] - d * R[0, 2], p[1] - d * R[1, 2], *Rotation.from_matrix(R).as_euler("ZXY"), d])


def sway(q0: float, amplitude: float):
    """A joint's trajectory ``(q, qdot)`` at time ``t`` [s]: a sine of ``amplitude`` [rad] around ``q0``."""
    w = 2.0 * math.pi / PERIOD
    return lambda t: (q0 + amplitude * math.sin(w * t), amplitude * w * math.cos(w * t))


def model(scene: RobotScene) -> Task:
    """The task on ``scene`` (the paper's cell, joints in command order)."""
    loop = Loop("d", Attachment("workpiece"), Attachment("laser_distance"),
                (("x", "y"), ("gamma", "a", "b", "d"), ()),
                path=[*plane(), ch.T("x", "x"), ch.T("y", "y"), *ch.euler("ZXY", ("gamma", "a", "b")),
                      ch.T("z", "d"), ch.Fixed(FLIP)],
                initial_guess=guess, description="workpiece (+ plane uncertainty) -> laser spot -> laser")
    q0 = cell.nominal_posture()
    outputs = [Output(n, "d", n, unit="m" if n in "xyd" else "rad") for n in ("d", "a", "b", "x", "y")]
    constraints = [Constraint("standoff", "d", "eq", STANDOFF, 2.0), Constraint("normal_a", "a", "eq", 0.0, 2.0),
                   Constraint("normal_b", "b", "eq", 0.0, 2.0), Constraint("spot_x", "x", "eq", SPOT[0], 1.0),
                   Constraint("spot_y", "y", "eq", SPOT[1], 1.0)]
    for i, joint in enumerate(scene.joint_names):
        outputs.append(Output(joint, None, joint, unit="rad"))
        if i < 6:  # robot 1 follows its trajectory
            amplitude = {0: SWAY[0], 3: SWAY[1]}.get(i, 0.0)
            constraints.append(Constraint(f"r1_{i + 1}", joint, "eq", sway(q0[i], amplitude), 2.0))
        else:  # robot 2's redundancy near its start
            constraints.append(Constraint(f"r2_{i - 5}", joint, "eq", float(q0[i]), 0.5, 0.1, level=1))
    laser = Measurement("z_d", "feature", "d", "d", variance=0.0005**2, unit="m")
    return Task("laser_standoff", scene, [loop], list(PLANE), outputs, constraints, [laser],
                description="laser standoff normal to the workpiece while robot 1 moves it")


class LaserStandoff(TaskRuntime):
    """The task's ROS interface: the laser's range is its one input."""

    name = "laser_standoff"
    description = "robot 2 holds its laser at a standoff, beam normal to the workpiece, while robot 1 moves"
    inputs = (Input("range", "/laser_distance/range", "sensor_msgs/msg/Range", "z_d: the distance along the beam",
                    measurement="z_d", reading=lambda m: m.range if m.min_range <= m.range <= m.max_range else None),)

    def default_cell(self) -> tuple[str, list[str]]:
        cfg = cell.load_cell_config()
        return cell.build_cell_urdf(cfg), cell.joint_names(cfg)

    def acceleration_limits(self) -> list[float]:
        return [4.0, 4.0, 4.0, 8.0, 8.0, 10.0, 3.0, 3.0, 3.0, 6.0, 6.0, 8.0]

    def build(self, scene: RobotScene, phase: str | None = None) -> None:
        self.task = model(scene)
        ekf = make_ekf(self.task, [1e-4, 1e-3, 1e-3], np.diag([1e-5, 1e-4, 1e-4]), np.diag([1e-8, 1e-8, 1e-8]))
        # no reading for 0.2 s: the plane is held where it was estimated, not left to drift
        self.controller = Controller(self.task, ekf, holds=[Hold("z_d", PLANE, 0.2)], phase=phase or "run")


def runtime(config_path: str | None = None) -> LaserStandoff:
    """The entry point (``itasc_core.tasks`` in pyproject.toml)."""
    return LaserStandoff(config_path)
