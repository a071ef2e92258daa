"""The simulated cell without ROS: joint integration and limits, the workpiece
contour, and the true frame poses against Pinocchio's forward kinematics."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from itasc_core.description.cell import error_matrix, joint_names, load_cell_config, nominal_posture
from itasc_sim_bridge.robots import JointLimits, VelocityControlledJoints
from itasc_sim_bridge.scene import Scene
from itasc_sim_bridge.workpiece import Contour, Workpiece, plate_mesh

CONFIG = Path(__file__).resolve().parents[2] / "config"


def _limits(n: int = 3) -> JointLimits:
    return JointLimits(np.full(n, -1.0), np.full(n, 1.0), np.full(n, 0.5), np.full(n, 2.0))


# --- joints --------------------------------------------------------------------------------
def test_command_moves_only_commanded_joint_by_the_integrated_amount():
    dt = 1e-3
    j = VelocityControlledJoints(_limits(), np.zeros(3), dt, command_timeout=0.1)
    v, a = 0.3, 2.0
    t = 0.0
    for k in range(1, 501):  # 0.5 s of commands at 1 kHz
        j.command(np.array([0.0, v, 0.0]), t)
        t = k * dt
        j.step(t)
    assert j.q[0] == 0.0 and j.q[2] == 0.0
    assert j.qdot[1] == pytest.approx(v, abs=1e-12)
    # ramp v/a at a, then cruise: q = v T - v^2 / (2 a)
    assert j.q[1] == pytest.approx(v * 0.5 - v * v / (2 * a), abs=1e-9)


def test_velocity_limit_and_watchdog_brake_to_rest():
    dt = 1e-3
    j = VelocityControlledJoints(_limits(), np.zeros(3), dt, command_timeout=0.1)
    vmax = 0.0
    for k in range(1, 401):
        j.command(np.array([5.0, 0.0, 0.0]), (k - 1) * dt)  # above the 0.5 rad/s limit
        j.step(k * dt)
        vmax = max(vmax, j.qdot[0])
    assert vmax == pytest.approx(0.5, abs=1e-12)
    assert not bool(j.watchdog_active[0])
    # last command at 0.399 s: the watchdog fires 0.1 s later, braking at 2 rad/s^2 takes 0.25 s
    q_stop = None
    for k in range(401, 900):
        j.step(k * dt)
        if k * dt < 0.499 - 1e-9:
            assert j.qdot[0] == pytest.approx(0.5)
        if k * dt > 0.5 + 0.25 + 2e-3:
            q_stop = j.q[0] if q_stop is None else q_stop
            assert j.qdot[0] == 0.0 and j.q[0] == q_stop
    assert bool(j.watchdog_active[0])


def test_position_limit_is_approached_with_braking_and_never_crossed():
    dt = 1e-3
    j = VelocityControlledJoints(_limits(1), np.array([0.9]), dt)
    for k in range(1, 2001):
        j.command(np.array([0.5]), (k - 1) * dt)
        j.step(k * dt)
        assert j.q[0] <= 1.0
    assert j.q[0] == pytest.approx(1.0, abs=1e-4)
    assert abs(j.qdot[0]) < 1e-2


def test_bad_command_is_rejected_and_changes_nothing():
    j = VelocityControlledJoints(_limits(), np.zeros(3), 1e-3)
    j.command(np.array([0.1, 0.2, 0.3]), 0.0)
    for bad in (np.array([0.1, 0.2]), np.array([0.0, np.nan, 0.0]), np.array([np.inf, 0.0, 0.0])):
        with pytest.raises(ValueError):
            j.command(bad, 0.001)
    j.step(0.001)
    assert j.qdot == pytest.approx([0.002, 0.002, 0.002])  # still ramping towards the good command


# --- workpiece -------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def contour() -> Contour:
    return Workpiece.from_yaml(CONFIG / "workpiece.yaml").contour


def test_contour_start_length_and_curvature_profile(contour):
    assert contour.length == pytest.approx(1.6, rel=1e-3)
    assert contour.point(0.0) == pytest.approx([0.25, 0.0], abs=1e-12)
    assert contour.tangent(0.0) == pytest.approx([0.0, 1.0], abs=1e-12)
    assert contour.normal(0.0) == pytest.approx([1.0, 0.0], abs=1e-12)
    s = np.linspace(0.0, contour.length, 2000, endpoint=False)
    k = contour.curvature(s)
    # the paper's Fig. 6b: curvature varying along the arc, a shallow concave stretch
    assert 9.0 < k.max() < 13.0
    assert -2.0 < k.min() < 0.0
    assert 1.0 / abs(k.min()) > 50 * 0.01  # concave radius far above the probe's


def test_contour_is_arc_length_parametrised_and_consistent(contour):
    s = np.linspace(0.0, contour.length, 4001)
    pts = contour.point(s)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert seg == pytest.approx(np.full(seg.size, contour.length / 4000), rel=1e-4)
    # counter-clockwise: positive enclosed area (shoelace)
    x, y = pts[:-1, 0], pts[:-1, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0.1
    # curvature = d(tangent angle)/ds
    th = np.unwrap(np.arctan2(contour.tangent(s)[:, 1], contour.tangent(s)[:, 0]))
    assert np.gradient(th, s)[5:-5] == pytest.approx(contour.curvature(s)[5:-5], abs=2e-3)


@pytest.mark.parametrize("s0", [0.0, 0.3, 0.77, 1.2, 1.59])
@pytest.mark.parametrize("d", [-0.02, -0.003, 0.004, 0.03])
def test_closest_inverts_point_plus_normal_offset(contour, s0, d):
    p = contour.point(s0) + d * contour.normal(s0)
    s, dist = contour.closest(p)
    assert dist == pytest.approx(d, abs=1e-9)
    assert min(abs(s - s0), contour.length - abs(s - s0)) < 1e-7
    assert contour.contains(p) == (d < 0)


def test_random_contour_is_seeded_and_within_bounds():
    a, b = Contour.random(7), Contour.random(7)
    assert a.point(0.5) == pytest.approx(b.point(0.5))
    assert Contour.random(8).point(0.5) != pytest.approx(a.point(0.5))
    k = a.curvature(np.linspace(0.0, a.length, 3000))
    assert a.length == pytest.approx(1.6, rel=1e-3) and k.max() <= 12.0 + 1e-6 and k.min() > -10.0
    assert a.point(0.0) == pytest.approx([0.25, 0.0]) and a.tangent(0.0) == pytest.approx([0.0, 1.0], abs=1e-9)


def test_plate_mesh_is_closed_and_outward(contour):
    wp = Workpiece(contour, 0.03)
    v, n, idx = plate_mesh(wp)
    tri = idx.reshape(-1, 3)
    # closed surface: the signed volume equals area x thickness
    a, b, c = v[tri[:, 0]], v[tri[:, 1]], v[tri[:, 2]]
    vol = np.sum(np.einsum("ij,ij->i", a, np.cross(b, c))) / 6.0
    pts = contour.polyline(0.001)
    area = 0.5 * np.sum(pts[:, 0] * np.roll(pts[:, 1], -1) - np.roll(pts[:, 0], -1) * pts[:, 1])
    assert vol == pytest.approx(area * 0.03, rel=1e-3)
    face_n = np.cross(b - a, c - a)
    assert np.all(np.einsum("ij,ij->i", face_n, n[tri[:, 0]]) > 0)  # winding agrees with the normals


# --- frames ---------------------------------------------------------------------------------
def _pin_frames(urdf: str, q: np.ndarray, names: list[str]) -> dict[str, np.ndarray]:
    model = pin.buildModelFromXML(urdf)
    data = model.createData()
    qq = pin.neutral(model)
    for n, v in zip(names, q, strict=True):
        qq[model.idx_qs[model.getJointId(n)]] = v
    pin.framesForwardKinematics(model, data, qq)
    return {model.frames[i].name: data.oMf[i].homogeneous.copy() for i in range(model.nframes)}


CONTRACT_FRAMES = ["robot1_base_link", "robot1_tool0", "workpiece", "camera1_optical_frame", "robot2_base_link",
                   "robot2_tool0", "ft_sensor", "probe", "camera2_optical_frame", "laser_distance", "laser_scanner"]


def test_scene_frames_equal_pinocchio_fk_of_the_true_urdf():
    err = {"calibration.robot2_base": [0.02, -0.01, 0.005, 0.01, -0.02, 0.03],
           "calibration.workpiece": [0.001, 0.002, 0.003, 0.01, 0.02, -0.01]}
    with Scene({**err, "people_scenario": "none"}, cameras=False, environment=False) as scene:
        rng = np.random.default_rng(0)
        q = nominal_posture(load_cell_config()) + rng.uniform(-0.3, 0.3, 12)
        scene.set_joint_positions(q)
        truth = _pin_frames(scene.true_urdf, q, scene.joint_names)
        nominal = _pin_frames(scene.nominal_urdf, q, scene.joint_names)
        # PyBullet keeps some of the URDF's numbers in single precision: 1e-6 (m, rad) is its rounding
        for f in CONTRACT_FRAMES:
            assert scene.frame_pose(f) == pytest.approx(truth[f], abs=1e-6), f
        # the errors are exactly where cell.py puts them
        E_base = error_matrix(err["calibration.robot2_base"])
        assert scene.frame_pose("robot2_base_link") == pytest.approx(nominal["robot2_base_link"] @ E_base, abs=1e-6)
        T_tool_wp = np.linalg.inv(nominal["robot1_tool0"]) @ nominal["workpiece"]
        assert scene.relative_pose("robot1_tool0", "workpiece") == pytest.approx(
            T_tool_wp @ error_matrix(err["calibration.workpiece"]), abs=1e-6)
        # the rendered plate moves with the true workpiece frame
        pos, quat = __import__("pybullet").getBasePositionAndOrientation(scene.workpiece_body, scene.client)
        assert np.array(pos) == pytest.approx(truth["workpiece"][:3, 3], abs=1e-6)


def test_scene_steps_integrate_commands_at_the_physics_rate():
    with Scene({"people_scenario": "none"}, cameras=False, environment=False) as scene:
        q0 = scene.joints.q.copy()
        names = joint_names(load_cell_config())
        i = names.index("robot2_joint_4")
        cmd = np.zeros(12)
        cmd[i] = 0.5
        for _ in range(250):  # 1 s: a command every 4 ms, as the solver sends them at 250 Hz
            scene.command(cmd)
            scene.step(4)
        assert scene.time == pytest.approx(1.0)
        moved = scene.joints.q - q0
        a = scene.limits.acceleration[i]
        # the ramp ends inside a step, where the trapezoid is off by at most a dt^2
        assert moved[i] == pytest.approx(0.5 * 1.0 - 0.25 / (2 * a), abs=a * scene.dt**2)
        assert np.all(np.delete(moved, i) == 0.0)


def test_camera2_sees_the_front_plane_the_edge_and_the_probe_in_contact():
    from test_sensors_contact import probe_target  # pytest puts this folder on sys.path

    with Scene({"people_scenario": "none", "camera.noise_std": 0.0}, environment=True) as scene:
        scene.pose_frame("probe", probe_target(scene, 0.5, 0.006), "robot2")
        img = scene.render("camera2")
        seg = scene.cameras["camera2"].last_segmentation
        body = seg & ((1 << 24) - 1)
        link = (seg >> 24) - 1
        plate = body == scene.workpiece_body
        probe = (body == scene.body) & (link == scene.link_index["probe"])
        # a good part of the image is plate, a good part is not: the edge runs through it
        assert 0.2 < plate.mean() < 0.9
        assert probe.sum() > 100
        # the plate's colour stands out: saturated blue where the plate is
        rgb = img[plate].astype(float)
        assert np.mean(rgb[:, 2] - np.maximum(rgb[:, 0], rgb[:, 1])) > 80
        # the contact point (probe side facing the contour, at the front plane) projects into the image
        c = scene.workpiece.contour
        p_wp = np.array([*(c.point(0.5) - 0.006 * c.normal(0.5)), 0.0])
        p_world = scene.frame_pose("workpiece") @ np.append(p_wp, 1.0)
        u, v = scene.cameras["camera2"].project(scene.frame_pose("camera2_optical_frame"), p_world[:3])
        assert 0 <= u < img.shape[1] and 0 <= v < img.shape[0]
