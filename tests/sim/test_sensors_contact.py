"""F/T and laser distance sensors of the simulated cell against the geometry.

The probe is posed into the true contour by inverse kinematics of robot 2 on
the true cell URDF (calibration errors set), then the readings are compared
with the contact spring, the probe's weight, the bias and the plane distance
computed here from the frames and the contour."""

from __future__ import annotations

import numpy as np
import pytest

from itasc_sim_bridge.scene import Scene
from itasc_sim_bridge.sensors.ft_sensor import GRAVITY
from itasc_sim_bridge.sensors.laser_distance import range_to_front_plane

K = 5000.0
BIAS = np.array([0.8, -0.5, 1.2, 0.02, -0.01, 0.005])
PARAMS = {
    "people_scenario": "none",
    "environment_config": "none",
    "ft.stiffness": K,
    "ft.friction": 0.02,
    "ft.bias": BIAS.tolist(),
    "ft.noise_force_std": 0.0,
    "ft.noise_torque_std": 0.0,
    "laser_distance.noise_std": 0.0,
    "calibration.robot2_base": [0.01, -0.015, 0.0, 0.0, 0.0, 0.01],
    "calibration.workpiece": [0.0, 0.0, 0.002, 0.005, -0.005, 0.0],
}


@pytest.fixture(scope="module")
def scene():
    with Scene(PARAMS, cameras=False, people=False, environment=False) as s:
        yield s


def probe_target(scene: Scene, s0: float, penetration: float, depth: float = 0.01) -> np.ndarray:
    """``T_world_probe`` with the probe axis ``R - penetration`` outside the contour at ``s0``.

    Orientation as at the nominal posture (probe z into the plate), turned
    with the contour tangent so the laser beam stays on the material side.
    """
    c = scene.workpiece.contour
    t = c.tangent(s0)
    th = np.arctan2(t[1], t[0]) - np.pi / 2
    Rz = np.array([[np.cos(th), -np.sin(th), 0], [np.sin(th), np.cos(th), 0], [0, 0, 1]])
    T = np.eye(4)
    T[:3, :3] = Rz @ np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    xy = c.point(s0) + (scene.probe_radius - penetration) * c.normal(s0)
    T[:3, 3] = [xy[0], xy[1], -depth]
    return scene.frame_pose("workpiece") @ T


def expected_static_wrench(scene: Scene, force_wp: np.ndarray, point_wp: np.ndarray | None) -> np.ndarray:
    T_ft, T_wp = scene.frame_pose("ft_sensor"), scene.frame_pose("workpiece")
    R = T_ft[:3, :3].T
    mass = float(scene.cell_cfg["probe"]["mass"])
    com = np.asarray(scene.cell_cfg["probe"]["com"], dtype=float)
    w = R @ (mass * GRAVITY)
    out = np.concatenate([w, np.cross(com, w)]) + BIAS
    if point_wp is not None:
        f = R @ T_wp[:3, :3] @ force_wp
        r = R @ (T_wp[:3, :3] @ point_wp + T_wp[:3, 3] - T_ft[:3, 3])
        out += np.concatenate([f, np.cross(r, f)])
    return out


@pytest.mark.parametrize("s0", [0.0, 0.45, 1.1])
@pytest.mark.parametrize("pen", [0.002, 0.006])
def test_ft_equals_spring_on_penetration_plus_weight_and_bias(scene, s0, pen):
    scene.pose_frame("probe", probe_target(scene, s0, pen), "robot2")
    scene.step(40)  # at rest, far from the previous reading: no sliding velocity, no friction
    wrench = scene.ft_wrench()
    c = scene.workpiece.contour
    n = np.array([*c.normal(s0), 0.0])
    axis_xy = c.point(s0) + (scene.probe_radius - pen) * c.normal(s0)
    # evaluated at the middle of the 10 mm immersed length, on the probe's surface facing the contour
    point = np.array([*(axis_xy - scene.probe_radius * c.normal(s0)), -0.005])
    expected = expected_static_wrench(scene, K * pen * n, point)
    # PyBullet's single-precision poses (~1e-7 m) times K = 5000 N/m: 1 mN
    assert wrench[:3] == pytest.approx(expected[:3], abs=1e-3)
    assert wrench[3:] == pytest.approx(expected[3:], abs=2e-4)
    # the contact force magnitude is K x penetration: the paper's z1 = K (y - R)
    contact_only = wrench - expected_static_wrench(scene, np.zeros(3), None)
    assert np.linalg.norm(contact_only[:3]) == pytest.approx(K * pen, rel=1e-4)
    assert scene.ft.contact.penetration == pytest.approx(pen, abs=3e-7)


def test_ft_without_contact_reads_weight_and_bias(scene):
    scene.pose_frame("probe", probe_target(scene, 0.3, -0.01), "robot2")  # 10 mm outside
    scene.step(40)
    assert scene.ft_wrench() == pytest.approx(expected_static_wrench(scene, np.zeros(3), None), abs=1e-9)
    assert scene.ft.contact is None
    # above the front plane: no contact even where the axis is over the material
    scene.pose_frame("probe", probe_target(scene, 0.3, 0.006, depth=-0.002), "robot2")
    scene.step(40)
    scene.ft_wrench()
    assert scene.ft.contact is None


def test_friction_opposes_sliding_along_the_contour(scene):
    s0, pen, v = 0.6, 0.006, 0.01
    c = scene.workpiece.contour
    scene.pose_frame("probe", probe_target(scene, s0, pen), "robot2")
    scene.step(40)
    scene.ft_wrench()
    scene.pose_frame("probe", probe_target(scene, s0 + v * 0.004, pen), "robot2", slide=True)
    scene.step(4)  # 4 ms later, 0.04 mm further along the contour: sliding at 0.01 m/s
    w = scene.ft_wrench()
    f_wp = scene.frame_pose("workpiece")[:3, :3].T @ scene.frame_pose("ft_sensor")[:3, :3] @ (
        w[:3] - expected_static_wrench(scene, np.zeros(3), None)[:3])
    t1 = np.array([*c.tangent(s0 + v * 0.004), 0.0])
    assert f_wp @ t1 == pytest.approx(-0.02 * K * pen, rel=2e-2)
    assert f_wp @ np.array([*c.normal(s0 + v * 0.004), 0.0]) == pytest.approx(K * pen, rel=1e-3)


def test_laser_distance_matches_the_front_plane(scene):
    scene.pose_frame("probe", probe_target(scene, 0.2, 0.006), "robot2")
    scene.step(4)
    r = scene.laser_range()
    T_wp_laser = np.linalg.inv(scene.frame_pose("workpiece")) @ scene.frame_pose("laser_distance")
    o, d = T_wp_laser[:3, 3], T_wp_laser[:3, 2]
    assert r == pytest.approx(-o[2] / d[2], abs=1e-5)  # the ray cast hits the plate's front face
    # cell.yaml: tip 0.245 m and sensor 0.06 m in front of the flange; the tip is 10 mm below the plane
    assert r == pytest.approx(0.245 - 0.06 - 0.01, abs=1e-5)
    assert scene.laser.last_hit_body == scene.workpiece_body
    assert range_to_front_plane(T_wp_laser, scene.workpiece.contour, 0.03, 0.6) == pytest.approx(r, abs=1e-5)


def test_laser_distance_off_the_plate_is_inf(scene):
    from itasc_core.description.cell import nominal_posture

    scene.set_joint_positions(nominal_posture(scene.cell_cfg))  # beam 10 mm beside the contour
    scene.step(4)
    T_wp_laser = np.linalg.inv(scene.frame_pose("workpiece")) @ scene.frame_pose("laser_distance")
    assert not scene.workpiece.contour.contains(T_wp_laser[:2, 3])
    assert scene.laser_range() == np.inf
    assert range_to_front_plane(T_wp_laser, scene.workpiece.contour, 0.03, 0.6) == np.inf


def test_sensor_noise_is_seeded_and_as_configured():
    noisy = {**PARAMS, "ft.noise_force_std": 0.2, "ft.noise_torque_std": 0.005, "laser_distance.noise_std": 0.001}

    def readings(seed: int) -> tuple[np.ndarray, np.ndarray]:
        with Scene({**noisy, "seed": seed}, cameras=False, people=False, environment=False) as s:
            s.pose_frame("probe", probe_target(s, 0.2, 0.006), "robot2")
            w, r = [], []
            for _ in range(300):
                s.step(4)
                w.append(s.ft_wrench())
                r.append(s.laser_range())
            return np.array(w), np.array(r)

    w1, r1 = readings(3)
    w2, r2 = readings(3)
    w3, _ = readings(4)
    assert np.array_equal(w1, w2) and np.array_equal(r1, r2)
    assert not np.array_equal(w1, w3)
    assert np.std(w1[:, :3], axis=0) == pytest.approx([0.2] * 3, rel=0.2)
    assert np.std(w1[:, 3:], axis=0) == pytest.approx([0.005] * 3, rel=0.2)
    assert np.std(r1) == pytest.approx(0.001, rel=0.2)
    assert np.mean(r1) == pytest.approx(0.175, abs=3e-4)
