"""Closed-loop kinematic simulation of the paper's task in pure Python.

The "true" cell is the cell URDF with calibration errors (robot 2's base,
the workpiece plane: the latter is loop d's uncertainty). The true contour is
a circle in the true workpiece plane, unknown to the controller apart from
its curvature estimate. Synthetic sensors read the true geometry: contact
force (stiffness K, with friction), the tangent angle as camera 2 would give
it, the laser distance to the true front plane, and a person's position as
the tracker would give it. The controller's joint velocities are integrated.
Everything is judged on the TRUE geometry, not on the controller's estimates.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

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

    def sensors(self, q, t, model, sdot_sign=1.0):
        g = self.geometry(q)
        readings = []
        pen = g["penetration"]
        f_probe = self.rng.normal(0.0, 0.5, 3)
        if pen > 0.0:
            f_wp = K * pen * np.array([*g["normal"], 0.0]) - MU * K * pen * g["tangent"] * sdot_sign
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


def _run(true: TrueCell, duration: float, dt: float = 0.01, weights=None, drift: bool = True):
    task = cf.build()
    if not drift:  # a perfectly calibrated cell: the plane stays put in the flange frame as robot 1 turns
        task.params["ekf"] = {**task.params["ekf"], "rotation_drift": [0.0] * task.nu}
    if weights:
        for k, v in weights.items():
            task.set_weight(k, v)
    ctl = cf.make_controller(task)
    ctl.task.contour.set_curvature(1.0 / CIRCLE_R)
    model = RobotScene.from_cell()  # the controller's nominal model, for the sensors' own conversions
    q = cell.nominal_posture()
    log = []
    t = 0.0
    while t < duration:
        g, readings, person = true.sensors(q, t, model)
        res = ctl.step(t, q, readings, [person])
        assert not res.fault, res.fault
        assert np.isfinite(res.qdot).all()
        log.append({"t": t, "phase": res.phase, "g": g, "y": res.outputs.copy(), "chi_u": res.chi_u.copy(),
                    "dist": true.person_distance(q, t), "head": true.head_in_camera(q, t)[:3],
                    "qdot": res.qdot.copy(), "q": q.copy()})
        q = q + dt * res.qdot
        t += dt
    return ctl, log


def _walk_in(t: float):
    start, stop = np.array([2.2, -2.5]), np.array([1.1, -0.45])
    T = 8.0
    return start + min(t / T, 1.0) * (stop - start), ((stop - start) / T if t < T else np.zeros(2))


@pytest.fixture(scope="module")
def experiment1():
    """Front-plane errors (loop d's uncertainty), a person walking towards robot 1 and stopping inside 0.7 m."""

    person = _walk_in
    true = TrueCell(plane_error=(0.0, 0.0, 0.002, 0.01, -0.008, 0.0), robot2_error=(0.0,) * 6, person=person)
    return true, *_run(true, duration=20.0, drift=False)



def test_approach_makes_contact_then_follows_the_unknown_contour(experiment1):
    true, ctl, log = experiment1
    phases = [e["phase"] for e in log]
    assert phases[0] == cf.APPROACH and phases[-1] == cf.CONTOUR
    late = [e for e in log if e["t"] > 14.0]
    pen = np.array([e["g"]["penetration"] for e in late])
    # force 30 N = 0.006 m penetration at K = 5000 N/m, judged on the true contour
    assert abs(pen.mean() - 0.006) < 5e-4 and pen.std() < 5e-4
    theta = np.array([e["g"]["theta"] for e in late])
    assert np.abs(theta).max() < 0.03
    depth = np.array([e["g"]["depth"] for e in late])
    assert np.abs(depth - 0.01).max() < 1e-3   # the laser estimated the plane's height error
    tilt = np.array([e["g"]["tilt"] for e in late])
    assert tilt.max() < 0.01                   # probe axis perpendicular to the true front plane
    # speed along the true contour (angle on the circle; counter-clockwise)
    ang = np.unwrap([e["g"]["angle"] for e in late])
    speed = (ang[-1] - ang[0]) * CIRCLE_R / (late[-1]["t"] - late[0]["t"])
    assert speed == pytest.approx(0.01, rel=0.1)


def test_minimum_distance_never_violated_and_camera_keeps_the_person_centred(experiment1):
    true, ctl, log = experiment1
    dist = np.array([e["dist"] for e in log])
    assert dist.min() >= 0.7 - 0.01
    assert dist[-1] < 0.75  # the person came inside the limit: the inequality had to act
    late = [e for e in log if e["t"] > 12.0]
    head = np.array([e["head"] for e in late])
    # the head on the optical axis: image offset x/z, y/z small
    assert np.abs(head[:, 0] / head[:, 2]).max() < 0.02
    assert np.abs(head[:, 1] / head[:, 2]).max() < 0.02


def test_estimator_finds_the_plane_errors(experiment1):
    true, ctl, log = experiment1
    chi_u = log[-1]["chi_u"]
    i = {n: k for k, n in enumerate(cf.UNCERTAINTY)}
    # true workpiece = nominal * error: dz along its normal is h_u
    assert chi_u[i["h_u"]] == pytest.approx(0.002, abs=5e-4)
    # the tilts are seen only through the spot's motion along the contour: a looser bound
    assert chi_u[i["alpha_u"]] == pytest.approx(0.01, abs=3e-3)
    assert chi_u[i["beta_u"]] == pytest.approx(-0.008, abs=3e-3)
    assert np.hypot(*(chi_u[[i["x_p"], i["y_p"]]] - true.person(log[-1]["t"])[0])) < 0.05


def test_experiment2_weights_zero_switch_off_loops_b_and_c():
    true = TrueCell(plane_error=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0), robot2_error=(0.0,) * 6,
                    person=lambda t: (np.array([1.1, -0.45]), np.zeros(2)))
    ctl, log = _run(true, duration=6.0, weights={"y7": 0.0, "y8": 0.0, "y9": 0.0, "y10": 0.0})
    dist = np.array([e["dist"] for e in log])
    # the person stands 0.5 m away: with loop b off, nothing pushes robot 1 away
    assert dist.min() < 0.6
    assert abs(dist[-1] - dist[0]) < 0.05


@pytest.mark.slow
def test_poorly_calibrated_robot2_base_is_compensated_by_the_sensors():
    """The relative pose of the robots is off by millimetres and 4 mrad (not modelled, as in the paper)."""
    true = TrueCell(plane_error=(0.0, 0.0, 0.002, 0.01, -0.008, 0.0),
                    robot2_error=(0.002, -0.002, 0.001, 0.0, 0.0, 0.004), person=_walk_in)
    ctl, log = _run(true, duration=16.0)
    late = [e for e in log if e["t"] > 10.0]
    pen = np.array([e["g"]["penetration"] for e in late])
    assert abs(pen.mean() - 0.006) < 5e-4
    assert np.abs([e["g"]["theta"] for e in late]).max() < 0.03
    assert np.abs(np.array([e["g"]["depth"] for e in late]) - 0.01).max() < 2e-3
    assert max(e["g"]["tilt"] for e in late) < 0.05
    assert min(e["dist"] for e in log) >= 0.7 - 0.01


def test_estimated_contour_lies_on_the_true_contour(experiment1):
    """Fig. 6a: the contact points accumulated by loop a's contour model, in the workpiece frame."""
    true, ctl, log = experiment1
    path = np.array(ctl.task.contour.path)
    after_contact = path[path[:, 0] > 0.01]
    assert after_contact[-1, 0] > 0.1  # more than 10 cm of contour travelled
    r = np.hypot(after_contact[:, 1] - true.centre[0], after_contact[:, 2] - true.centre[1])
    assert np.abs(r - CIRCLE_R).max() < 5e-4
    # each point carries the estimated tangent: the circle's there (the direction the contour goes on)
    radial = np.arctan2(after_contact[:, 2] - true.centre[1], after_contact[:, 1] - true.centre[0])
    seg = np.diff(after_contact[:, 1:3], axis=0)
    rel = after_contact[:-1, 1:3] - true.centre
    sense = np.sign(np.median(rel[:, 0] * seg[:, 1] - rel[:, 1] * seg[:, 0]))  # counter-clockwise: +1
    off = np.angle(np.exp(1j * (after_contact[:, 3] - radial - sense * np.pi / 2)))
    assert np.abs(off).max() < 0.03


def test_reported_arc_length_and_contour_in_the_workpiece_frame(experiment1):
    true, ctl, log = experiment1
    task = ctl.task
    y2 = [e["y"][task.output_index["y2"]] for e in log]
    assert y2[-1] == pytest.approx(task.contour.s_total) and y2[-1] > 0.1
    assert np.all(np.diff(y2) >= -1e-6)  # nanometre jitter of the closure during the approach
    pts = task.contour.estimated_contour(log[-1]["chi_u"])
    assert pts.shape == (len(task.contour.path), 3)
    # the plane estimate moves the points out of z = 0 of the modelled frame by about h_u (2 mm)
    assert np.abs(pts[:, 2]).max() < 0.01 and np.abs(pts[:, 2]).mean() > 5e-4


class _Host(_Quiet):
    """What the solver node does for a runtime offline: the effective weights (configured x the runtime's
    supervision, as the node's ``reweigh``); publications and logs are dropped."""

    def __init__(self, runtime) -> None:
        self.runtime = runtime
        self.configured: dict[str, float] = {}

    def reweigh(self) -> None:
        task = self.runtime.task
        for name, w in self.configured.items():
            task.set_weight(name, w * self.runtime.weight_scale(name))


def _odometry(est: ExternalEstimate, stamp: float):
    """The tracker's closest person as it publishes it (/people/closest)."""
    from nav_msgs.msg import Odometry

    from itasc_core.node_shell import to_stamp

    msg = Odometry()
    msg.header.frame_id, msg.header.stamp, msg.child_frame_id = "world", to_stamp(stamp), "person_1"
    msg.pose.pose.position.x, msg.pose.pose.position.y = (float(v) for v in est.value)
    msg.twist.twist.linear.x, msg.twist.twist.linear.y = (float(v) for v in est.velocity)
    cp, cv = np.zeros((6, 6)), np.zeros((6, 6))
    cp[:2, :2], cv[:2, :2] = est.cov_pos, est.cov_vel
    msg.pose.covariance, msg.twist.covariance = cp.ravel().tolist(), cv.ravel().tolist()
    return msg


def run_outage(person_xy, silent=(4.0, 12.0), duration: float = 15.0, period: float = 0.004,
               **params) -> dict[str, np.ndarray]:
    """The paper's task's runtime (its supervision, fallback and camera priority; ``params`` override its
    parameters, e.g. ``fallback_speed``) on the true cell with the sim's calibration errors and drives: each
    joint's velocity moves towards the command at most by its acceleration limit (1 ms steps), the solver
    within ``acceleration_share`` 0.7 of those limits. One person stands at ``person_xy`` [m]; the tracker is
    silent from ``silent[0]`` to ``silent[1]`` [s]. Returns per period: time ``t`` [s], the true contact force
    ``force`` [N] (K x penetration, 0 without contact), ``distance`` [m] of robot 1's flange from the person and
    ``lost`` (the fallback in force)."""
    from itasc_core.control.drive_limits import DriveLimits, commanded_acceleration
    from itasc_core.runtime import StepInputs
    from itasc_core.tasks.contour_following.runtime import ACCELERATION_LIMITS, ContourFollowingRuntime

    person = np.asarray(person_xy, dtype=float)
    true = TrueCell(plane_error=(0.0, 0.0, 0.002, 0.005, -0.005, 0.0),
                    robot2_error=(0.004, -0.012, 0.006, 0.0, 0.0, 0.008), person=lambda t: (person, np.zeros(2)))
    rt = ContourFollowingRuntime()
    rt.params.update(params)
    rt.host = host = _Host(rt)
    model = RobotScene.from_cell()
    rt.build(model)
    ctl = rt.controller
    ctl.task.contour.set_curvature(1.0 / CIRCLE_R)
    host.configured = {c.name: c.weight for c in ctl.task.constraints}
    host.reweigh()
    limits = np.asarray(ACCELERATION_LIMITS)
    drive = ctl.drive_limits = DriveLimits.for_scene(model, commanded_acceleration(list(limits), 0.7, 12),
                                                     period=period)
    sensor_model = RobotScene.from_cell()
    q, qdot = cell.nominal_posture(), np.zeros(12)
    log: dict[str, list] = {"t": [], "force": [], "distance": [], "lost": []}
    for k in range(int(round(duration / period))):
        t = k * period
        g, readings, est = true.sensors(q, t, sensor_model)
        rt.q = q
        step = StepInputs(readings=list(readings))
        rt.sup.ft(t, next(r.value for r in readings if r.name == "z1"))  # the F/T watchdog's arrival
        if not silent[0] <= t < silent[1]:
            rt.on_inputs([("person", t, _odometry(est, t))], step)
        rt.supervise(t)
        rt.before_step(t, step)
        drive.prepare(q, qdot, t)
        res = ctl.step(t, q, step.readings, step.externals)
        assert not res.fault, res.fault
        rt.after_step(t, res)
        command = drive.command(res.qdot, res.solved)
        for _ in range(int(round(period / 0.001))):  # the sim's drives
            dv = np.clip(command - qdot, -limits * 0.001, limits * 0.001)
            q, qdot = q + 0.001 * (qdot + 0.5 * dv), qdot + dv
        true.scene.update(q)
        log["t"].append(t)
        log["force"].append(K * max(g["penetration"], 0.0))
        log["distance"].append(float(np.hypot(*(true.scene.pose("robot1_tool0")[:2, 3] - person))))
        log["lost"].append(rt.person_lost)
    return {k: np.asarray(v) for k, v in log.items()}


@pytest.mark.slow
@pytest.mark.parametrize("person_xy", [(1.5, -0.8), (0.4, -0.9)])
def test_the_tracker_fallback_grows_no_faster_than_robot_2_keeps_the_contact(person_xy):
    """The cases ``fallback_speed``'s and ``max_inflation``'s defaults are chosen on (docs/readings.md): a
    person standing to the right or the left in front of robot 1, the tracker silent for 14 s. Robot 1 retreats
    from where the person was last seen until the growth is capped, and with the tracker back its camera
    pointing resumes below the contact. The true force stays within 3 N of 30 N while the fallback is in force
    (what the defaults are chosen by) and within 5 N while camera pointing returns afterwards."""
    log = run_outage(person_xy, silent=(4.0, 18.0), duration=20.0)
    lost = np.flatnonzero(log["lost"])
    assert lost.size and log["t"][lost[0]] == pytest.approx(5.0, abs=0.01) and log["t"][lost[-1]] < 18.0
    error = np.abs(log["force"] - 30.0)
    assert error[(log["t"] >= 3.0) & (log["t"] < 18.0)].max() <= 3.0
    assert error[log["t"] >= 18.0].max() <= 5.0
    assert log["distance"][-1] - log["distance"][lost[0]] > 0.1  # the fallback's growth made robot 1 retreat
