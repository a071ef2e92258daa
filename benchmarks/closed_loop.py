"""The paper's task in an offline closed loop with the drives: smoothness, contact and camera pointing (not a test).

The true cell is the cell URDF with calibration errors (robot 2's base, the workpiece plane); the true
contour is a circle in the true workpiece plane, unknown to the controller apart from its curvature.
Synthetic sensors read the true geometry (:class:`TrueCell`): the contact force (stiffness ``K``, friction
``MU``, noise, the probe's weight and a bias), the tangent angle as camera 2 gives it, the laser distance to
the true front plane and the person as the tracker gives it. :func:`run` steps the task's runtime (its
supervision, fallback and camera priority) and the solver node's drives' limits
(:class:`~itasc_core.control.drive_limits.DriveLimits`, ``config/solver.yaml``'s settings) at 250 Hz, and
the drives follow each command at their acceleration limits in 1 ms steps, as the sim's do. Everything is
judged on the true geometry. No PyBullet and no ROS graph: a case of 40 s runs in seconds, which makes it
the place to try a change of the drives' limits before a full lockstep run.

``tests/core/test_closed_loop.py`` uses the same cell and loop. Run:
``.venv/bin/python benchmarks/closed_loop.py [--duration S] [--cases NAME,...] [--lower-level-reach R]
[--solve-from rest|present]``.
Per case (a person standing at one place, or walking to and fro) it prints the commands' reversal share and
acceleration (``command_reversal_share``, ``command_acceleration_rms_rad_s2`` as the experiments' report
computes them), the true force's RMS error, the true theta's RMS while in contact, robot 1's least flange
distance from the person, camera 1's horizontal offset of the true head from its optical axis (RMS, at the
head's distance) and the share of the steps with camera pointing demoted, from 4 s on, and how far robot 1's
flange got from its first place over the whole case (drift). The last line is JSON with every case's
figures.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from itasc_core.analysis.report import smoothness
from itasc_core.control.drive_limits import SOLVE_FROM
from itasc_core.controller import ExternalEstimate, Reading
from itasc_core.description import cell
from itasc_core.model.chains import invert
from itasc_core.model.robots import RobotScene
from itasc_core.runtime import _Quiet
from itasc_core.tasks import contour_following as cf

K = 5000.0
MU = 0.05  # friction coefficient: biases the force-based tangent angle
CIRCLE_R = 0.15


class TrueCell:
    """The real cell: kinematics with calibration errors, a circular contour, a walking person."""

    def __init__(self, plane_error, robot2_error, gap: float = 0.003, person=None):
        cfg = cell.load_cell_config()
        errors = cell.CellErrors(robot2_base=tuple(robot2_error), workpiece=tuple(plane_error))
        self.scene = RobotScene(cell.build_cell_urdf(cfg, errors), cell.joint_names(cfg))
        self.R = float(cfg["probe"]["radius"])
        self.rng = np.random.default_rng(5)
        q0 = cell.nominal_posture(cfg)
        self.scene.update(q0)
        tip = self._in_workpiece(self.scene.pose("probe"))[:3, 3]
        # circle tangent to the probe's -x side of the workpiece... its rightmost point gap away from the probe
        self.centre = np.array([tip[0] - self.R - gap - CIRCLE_R, tip[1]])
        self.person = person or (lambda t: (np.array([0.9, -2.5]), np.zeros(2)))
        self.mass = float(cfg["probe"]["mass"])
        self.bias = np.array([0.8, -0.5, 1.2])

    def _in_workpiece(self, T):
        return invert(self.scene.pose("workpiece")) @ T

    def geometry(self, q):
        """True quantities: penetration, contact angle on the circle, theta, depth, tilts."""
        self.scene.update(q)
        P = self._in_workpiece(self.scene.pose("probe"))
        axis_pt = P[:3, 3]
        v = axis_pt[:2] - self.centre
        rho = float(np.hypot(*v))
        n = v / rho  # outward normal at the closest contour point
        tangent = np.array([-n[1], n[0], 0.0])  # counter-clockwise
        o2a = P[:3, :3] @ np.diag([-1.0, 1.0, -1.0])  # probe rotated pi about y
        t_o2a = o2a.T @ tangent
        theta = -math.atan2(t_o2a[1], t_o2a[0])
        z_axis = o2a[:, 2]  # should be the plane normal (0, 0, 1)
        return {"penetration": self.R - (rho - CIRCLE_R), "angle": math.atan2(n[1], n[0]), "theta": theta,
                "depth": -axis_pt[2], "tilt": math.hypot(z_axis[0], z_axis[1]), "normal": n, "tangent": tangent,
                "P": P}

    def sensors(self, q, t, model):
        g = self.geometry(q)
        readings = []
        pen = g["penetration"]
        f_probe = self.rng.normal(0.0, 0.5, 3)
        if pen > 0.0:
            f_wp = K * pen * np.array([*g["normal"], 0.0]) - MU * K * pen * g["tangent"]
            f_probe += g["P"][:3, :3].T @ f_wp
        # the sensor also carries the probe's weight and a bias; the controller's model removes them
        R_ft = self.scene.pose("ft_sensor")[:3, :3]
        reading = f_probe + self.mass * (R_ft.T @ np.array([0.0, 0.0, -9.81])) + self.bias
        model.update(q)
        contact = cf.contact_force(reading, model.pose("ft_sensor")[:3, :3], self.mass, self.bias)
        z1, z2 = cf.force_measurements(contact)
        readings += [Reading("z1", z1, stamp=t), Reading("z2", z2, stamp=t)]
        if pen > 0.0:
            # camera 2: the true tangent line's angle in the image (from +u towards +v)
            C = invert(self.scene.pose("camera2_optical_frame")) @ self.scene.pose("workpiece")
            d = C[:3, :3] @ g["tangent"]
            angle = (np.arctan2(d[1], d[0]) + np.pi / 2) % np.pi - np.pi / 2 + self.rng.normal(0.0, 0.01)
            readings.append(Reading("z3", cf.camera_theta(angle, cf.camera2_rotation(model)), stamp=t))
        L = self._in_workpiece(self.scene.pose("laser_distance"))
        o, b = L[:3, 3], L[:3, 2]
        readings.append(Reading("z6", float(-o[2] / b[2]) + self.rng.normal(0.0, 2e-4), stamp=t))
        pos, vel = self.person(t)
        person = ExternalEstimate(["x_p", "y_p"], pos + self.rng.normal(0.0, 0.01, 2), vel,
                                  np.eye(2) * 1e-4, np.eye(2) * 1e-2, stamp=t)
        return g, readings, person

    def person_distance(self, q, t):
        self.scene.update(q)
        p = self.scene.pose("workpiece")[:3, 3]
        pos, _ = self.person(t)
        return float(np.hypot(*(pos - p[:2])))

    def head_in_camera(self, q, t, head=1.7):
        self.scene.update(q)
        pos, _ = self.person(t)
        C = self.scene.pose("camera1_optical_frame")
        return invert(C) @ np.array([pos[0], pos[1], head, 1.0])



class Host(_Quiet):
    """What the solver node does for a runtime offline: the effective weights (configured x the runtime's
    supervision, as the node's ``reweigh``); publications and logs are dropped."""

    def __init__(self, runtime) -> None:
        self.runtime = runtime
        self.configured: dict[str, float] = {}

    def reweigh(self) -> None:
        task = self.runtime.task
        for name, w in self.configured.items():
            task.set_weight(name, w * self.runtime.weight_scale(name))


def odometry(est: ExternalEstimate, stamp: float):
    """The tracker's closest person as it publishes it (/people/closest)."""
    from nav_msgs.msg import Odometry

    from itasc_core.nodes.shell import to_stamp

    msg = Odometry()
    msg.header.frame_id, msg.header.stamp, msg.child_frame_id = "world", to_stamp(stamp), "person_1"
    msg.pose.pose.position.x, msg.pose.pose.position.y = (float(v) for v in est.value)
    msg.twist.twist.linear.x, msg.twist.twist.linear.y = (float(v) for v in est.velocity)
    cp, cv = np.zeros((6, 6)), np.zeros((6, 6))
    cp[:2, :2], cv[:2, :2] = est.cov_pos, est.cov_vel
    msg.pose.covariance, msg.twist.covariance = cp.ravel().tolist(), cv.ravel().tolist()
    return msg


#: the calibration errors of the loop (x, y, z [m], roll, pitch, yaw [rad]): the workpiece plane's
#: (loop d's uncertainty) and robot 2's base
PLANE_ERROR = (0.0, 0.0, 0.002, 0.005, -0.005, 0.0)
ROBOT2_ERROR = (0.004, -0.012, 0.006, 0.0, 0.0, 0.008)


def run(person: Callable[[float], tuple[np.ndarray, np.ndarray]], duration: float = 15.0,
        silent: tuple[float, float] = (math.inf, math.inf), period: float = 0.004, tracker_period: float = 0.04,
        drive: dict | None = None, push: tuple[float, float, float] | None = None,
        **params) -> dict[str, np.ndarray]:
    """The paper's task's runtime on the true cell with the drives, one person (``person(t)``: position and
    velocity [m, m/s] in the world), the tracker's estimate every ``tracker_period`` [s] but silent from
    ``silent[0]`` to ``silent[1]`` [s], for ``duration`` [s] at the control ``period`` [s].

    ``drive`` overrides the solver node's parameters of the drives' limits (``config/solver.yaml``:
    ``acceleration_limits``, ``acceleration_share``, ``lower_level_reach``, ``solve_from``,
    ``joint_limit_margin``, ``joint_limit_horizon``; ValueError for a bad value); ``params``
    override the task runtime's parameters (e.g. ``fallback_speed``). The drives follow each command at
    the task's acceleration limits in 1 ms steps. ``push = (t0, t1, speed)``: from ``t0`` to ``t1`` [s]
    robot 2's joints also move, uncommanded, to take the probe off the contour at ``speed`` [m/s] (a
    disturbance the controller sees only through ``q``).

    Returns per period: time ``t`` [s], the true contact force ``force`` [N] (K x penetration, 0 without
    contact), ``distance`` [m] of robot 1's flange from the person, ``lost`` (the tracker fallback in
    force), ``command`` [rad/s], ``camera_offset`` [m] (the true head's horizontal offset from camera 1's
    optical axis at its distance), ``demoted`` (camera pointing below the contact), ``contact`` (the task's
    phase says so) and ``flange`` [m] (robot 1's flange, world x, y).
    """
    from solver import node_parameters

    from itasc_core.control.drive_limits import DriveLimits
    from itasc_core.runtime import StepInputs
    from itasc_core.tasks.contour_following.runtime import ACCELERATION_LIMITS, ContourFollowingRuntime

    true = TrueCell(plane_error=PLANE_ERROR, robot2_error=ROBOT2_ERROR, person=person)
    rt = ContourFollowingRuntime()
    rt.params.update(params)
    rt.host = host = Host(rt)
    model = RobotScene.from_cell()
    rt.build(model)
    ctl = rt.controller
    ctl.task.contour.set_curvature(1.0 / CIRCLE_R)
    host.configured = {c.name: c.weight for c in ctl.task.constraints}
    host.reweigh()
    ctl.drive_limits = limits = DriveLimits.from_parameters(model, {**node_parameters(), **(drive or {})}, period)
    reach = np.asarray(ACCELERATION_LIMITS) * 0.001  # the drives' change in one 1 ms step
    sensor_model = RobotScene.from_cell()
    q, qdot = cell.nominal_posture(), np.zeros(12)
    keys = ("t", "force", "theta", "distance", "lost", "command", "camera_offset", "demoted", "contact", "flange")
    log: dict[str, list] = {k: [] for k in keys}
    every = max(1, int(round(tracker_period / period)))
    for k in range(int(round(duration / period))):
        t = k * period
        g, readings, est = true.sensors(q, t, sensor_model)
        rt.q = q
        step = StepInputs(readings=list(readings))
        rt.sup.ft(t, next(r.value for r in readings if r.name == "z1"))  # the F/T watchdog's arrival
        if not silent[0] <= t < silent[1] and k % every == 0:
            rt.on_inputs([("person", t, odometry(est, t))], step)
        rt.supervise(t)
        rt.before_step(t, step)
        limits.prepare(q, qdot, t)
        res = ctl.step(t, q, step.readings, step.externals)
        if res.fault:
            raise RuntimeError(f"control step at {t:.3f} s: {res.fault}")
        rt.after_step(t, res)
        command = limits.command(res.qdot, res.solved)
        pushed = np.zeros(12)
        if push is not None and push[0] <= t < push[1]:  # robot 2's joints: y3's row, backwards
            a = ctl.task.A[ctl.task.output_index["y3"], 6:]
            pushed[6:] = -push[2] * a / float(a @ a)
        for _ in range(int(round(period / 0.001))):  # the sim's drives
            dv = np.clip(command - qdot, -reach, reach)
            q, qdot = q + 0.001 * (qdot + 0.5 * dv + pushed), qdot + dv
        head = true.head_in_camera(q, t)  # the true cell at the new q (it updates its scene)
        pos, _ = person(t)
        log["t"].append(t)
        log["force"].append(K * max(g["penetration"], 0.0))
        log["theta"].append(g["theta"] if g["penetration"] > 0.0 else math.nan)
        flange = true.scene.pose("robot1_tool0")[:2, 3]
        log["distance"].append(float(np.hypot(*(flange - pos))))
        log["flange"].append(flange.copy())
        log["lost"].append(rt.person_lost)
        log["command"].append(command)
        log["camera_offset"].append(abs(head[0]) if head[2] > 0.0 else math.inf)
        log["demoted"].append(rt._camera.demoted)
        log["contact"].append(rt.contact)
    return {k: np.asarray(v) for k, v in log.items()}


def standing(x: float, y: float) -> Callable[[float], tuple[np.ndarray, np.ndarray]]:
    """A person standing at ``(x, y)`` [m] in the world."""
    p = np.array([x, y])
    return lambda t: (p, np.zeros(2))


def to_and_fro(x: float, y: float, dy: float = 1.2, speed: float = 0.3) -> Callable[[float], tuple[np.ndarray,
                                                                                                     np.ndarray]]:
    """A person walking from ``(x, y)`` [m] ``dy`` [m] along +y and back at ``speed`` [m/s], again and again."""
    leg = dy / speed

    def person(t: float) -> tuple[np.ndarray, np.ndarray]:
        phase = t % (2.0 * leg)
        forward = phase < leg
        along = speed * (phase if forward else 2.0 * leg - phase)
        return np.array([x, y + along]), np.array([0.0, speed if forward else -speed])
    return person


def scripted(path: list[dict[str, Any]]) -> Callable[[float], tuple[np.ndarray, np.ndarray]]:
    """A person walking ``path`` again and again: waypoints as ``config/people/`` gives them (``xy`` [m],
    ``speed`` [m/s] from the waypoint before, ``pause`` [s]), timed by the sim's own scripted path."""
    from itasc_sim_bridge.people import PeopleScenario

    walk = PeopleScenario.from_dict({"persons": [{"id": 1, "path": path, "loop": True}]}).persons[0].path

    def person(t: float) -> tuple[np.ndarray, np.ndarray]:
        xy, heading, speed = walk.state(t)
        return xy, speed * np.array([math.cos(heading), math.sin(heading)])
    return person


#: the cases: people in front of robot 1, beside it, out of camera 1's reach, walking to and fro, walking
#: up to 0.55 m of robot 1's flange (at 0.87, 0) at 1.5 m/s from 3 m away and back, as the held-out cells draw,
#: and walking up to 0.47 m of it at 1.1 m/s to stand there 5.6 s, then away, again and again (a tuning cell's)
CASES: dict[str, Callable[[float], tuple[np.ndarray, np.ndarray]]] = {
    "front": standing(1.2, -1.0),
    "left": standing(0.4, -0.9),
    "far": standing(3.0, -2.5),
    "walking": to_and_fro(1.2, -1.0),
    "walk_up": to_and_fro(0.87, -3.0, dy=2.45, speed=1.5),
    "walk_up_and_stay": scripted([{"xy": [1.9, -2.4], "pause": 0.7},
                                  {"xy": [0.71, -0.44], "speed": 1.13, "pause": 5.6},
                                  {"xy": [1.25, -1.1], "speed": 1.32, "pause": 3.7},
                                  {"xy": [1.9, -2.4], "speed": 0.8}]),
}
#: figures from this time [s] on (the approach and the first contact before it)
SETTLED = 4.0


def figures(log: dict[str, np.ndarray], period: float = 0.004) -> dict[str, float]:
    """A run's figures from :data:`SETTLED` on (see the module docstring)."""
    keep = log["t"] >= SETTLED
    smooth = smoothness(log["command"][keep], log["t"][keep])
    return {"command_reversal_share": smooth["command_reversal_share"],
            "command_acceleration_rms_rad_s2": smooth["command_acceleration_rms_rad_s2"],
            "force_rms_error_N": float(np.sqrt(np.mean((log["force"][keep] - 30.0) ** 2))),
            "theta_rms_deg": float(np.degrees(np.sqrt(np.nanmean(log["theta"][keep] ** 2)))),
            "min_distance_m": float(log["distance"][keep].min()),
            "camera1_offset_rms_m": float(np.sqrt(np.mean(log["camera_offset"][keep] ** 2))),
            "camera_demoted_share": float(np.mean(log["demoted"][keep])),
            "flange_drift_m": float(np.linalg.norm(log["flange"] - log["flange"][0], axis=1).max())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=30.0, help="seconds of each case (default 30)")
    parser.add_argument("--cases", default=",".join(CASES), help="comma separated, from: " + ", ".join(CASES))
    parser.add_argument("--lower-level-reach", type=float, default=None,
                        help="instead of config/solver.yaml's (0: off)")
    parser.add_argument("--solve-from", choices=SOLVE_FROM, default=None,
                        help="where the solve within the box starts, instead of config/solver.yaml's")
    args = parser.parse_args()
    names = [n.strip() for n in args.cases.split(",") if n.strip()]
    unknown = [n for n in names if n not in CASES]
    if unknown:
        raise SystemExit(f"closed_loop.py: no case {unknown[0]!r}; the cases are {', '.join(CASES)}")
    drive = {} if args.solve_from is None else {"solve_from": args.solve_from}
    if args.lower_level_reach is not None:
        drive["lower_level_reach"] = args.lower_level_reach
    from solver import node_parameters

    from itasc_core.control.drive_limits import DriveLimits

    try:  # the overrides checked where run() uses them, before the first case
        DriveLimits.from_parameters(RobotScene.from_cell(), {**node_parameters(), **drive}, 0.004)
    except ValueError as e:
        raise SystemExit(f"closed_loop.py: {e}") from None
    out = {}
    print(f"{'case':16s} {'reversals':>9s} {'accel.':>7s} {'force':>6s} {'theta':>6s} {'min d':>6s} {'camera':>7s} "
          f"{'demoted':>7s} {'drift':>6s}")
    print(f"{'':16s} {'[%]':>9s} {'[r/s2]':>7s} {'[N]':>6s} {'[deg]':>6s} {'[m]':>6s} {'[m]':>7s} {'[%]':>7s} "
          f"{'[m]':>6s}")
    for name in names:
        f = out[name] = figures(run(CASES[name], duration=args.duration, drive=drive))
        print(f"{name:16s} {100 * f['command_reversal_share']:9.1f} {f['command_acceleration_rms_rad_s2']:7.2f} "
              f"{f['force_rms_error_N']:6.2f} {f['theta_rms_deg']:6.2f} {f['min_distance_m']:6.3f} "
              f"{f['camera1_offset_rms_m']:7.3f} "
              f"{100 * f['camera_demoted_share']:7.1f} {f['flange_drift_m']:6.2f}", flush=True)
    print(json.dumps({"duration_s": args.duration, "cases": out}))


if __name__ == "__main__":
    main()
