"""The robot mask from the cell's link geometry: scan points on the robots are dropped, a person
standing beside a robot is not. PyBullet scans of the cell URDF (the sim bridge's scanner)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from itasc_core.description.cell import build_cell_urdf, joint_names, nominal_posture
from itasc_people_tracker.robot_mask import RobotMask, collision_shapes, surface_distance
from itasc_people_tracker.tracker import PeopleTracker, TrackerConfig

pb = pytest.importorskip("pybullet")
people = pytest.importorskip("itasc_sim_bridge.people")

ROBOT2_BASE = np.array([2.3, 0.0])
ROBOT2_COLUMN = 0.192  # radius [m] of robot 2's base column at the scanner's height (kuka_ir361.urdf)
LEG_SPACING, LEG_RADIUS = 0.22, 0.06  # the scenario defaults (itasc_sim_bridge.people)
# robot 2 turned towards the scanner and bent down: its wrist (link 5) crosses the scan plane
LOW_ARM = {"robot2_joint_1": 1.57, "robot2_joint_2": 1.3, "robot2_joint_3": 1.2, "robot2_joint_5": 0.8}


def _stand_beside_robot2(gap: float) -> float:
    """Distance [m] of the torso centre in front of robot 2's base (facing it, legs side by side)
    that leaves ``gap`` [m] between the nearer leg's surface and the base column's surface."""
    return float(np.sqrt((ROBOT2_COLUMN + gap + LEG_RADIUS) ** 2 - (LEG_SPACING / 2) ** 2))


def _scenario(tmp_path: Path, gap: float, duration: float) -> Path:
    """One person walks in from the scanner's side after the start-up phase and stands facing robot 2."""
    y = -_stand_beside_robot2(gap)
    spec = {
        "duration": duration,
        "persons": [{"id": 1, "appear": 1.5, "path": [{"xy": [2.3, -2.8]}, {"xy": [2.3, y], "speed": 1.0}]}],
    }
    path = tmp_path / "beside_robot2.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


def _posture(changes: dict[str, float] | None = None) -> dict[str, float]:
    q = dict(zip(joint_names(), (float(v) for v in nominal_posture()), strict=True))
    q.update(changes or {})
    return q


def _mask(q: dict[str, float] | None) -> RobotMask:
    mask = RobotMask(build_cell_urdf())
    if q is not None:
        assert mask.set_joint_positions(list(q), list(q.values())) == 12
    return mask


def test_surface_distance_of_the_primitives():
    urdf = """<robot name="r"><link name="a">
      <collision><origin xyz="1 0 0" rpy="0 0 0"/><geometry><box size="0.2 0.4 0.6"/></geometry></collision>
      <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.1" length="0.4"/></geometry></collision>
      <collision><geometry><sphere radius="0.3"/></geometry></collision>
      <collision><geometry><mesh filename="x.stl"/></geometry></collision></link></robot>"""
    shapes, unsupported = collision_shapes(urdf)
    assert [s.kind for s in shapes] == ["box", "cylinder", "sphere"] and unsupported == ["a"]
    box, cyl, sph = shapes
    q = np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0], [0.0, 0.5, 0.0], [0.3, 0.5, 0.0], [0.0, 0.0, 0.5]])
    # box of half extents (0.1, 0.2, 0.3), in its own frame
    np.testing.assert_allclose(surface_distance(q, box), [-0.1, 0.2, 0.3, np.hypot(0.2, 0.3), 0.2])
    # cylinder radius 0.1, half length 0.2 along z
    np.testing.assert_allclose(surface_distance(q, cyl), [-0.1, 0.2, 0.4, np.hypot(0.3, 0.5) - 0.1, 0.3])
    np.testing.assert_allclose(surface_distance(q, sph), np.linalg.norm(q, axis=1) - 0.3)


def test_scan_points_on_the_robots_are_masked_and_a_person_beside_them_is_not(tmp_path):
    from itasc_sim_bridge.sensors.laser_scanner import LaserScanner

    scenario = people.PeopleScenario.from_yaml(_scenario(tmp_path, 0.3, 5.0))
    postures = (_posture(LOW_ARM), _posture())
    cid = pb.connect(pb.DIRECT)
    try:
        body = people.load_nominal_cell(cid)
        index = {pb.getJointInfo(body, j, physicsClientId=cid)[1].decode(): j
                 for j in range(pb.getNumJoints(body, physicsClientId=cid))}
        crowd = people.People(cid, scenario)
        scanner = LaserScanner(cid, people._scanner_pose_from_cell(), noise_std=0.01)
        link_names = {j: pb.getJointInfo(body, j, physicsClientId=cid)[12].decode() for j in index.values()}
        legs = {b for part, b in crowd.body_ids(1).items() if part.startswith("leg")}
        scans = []
        # the low arm before the person appears; the nominal posture with the person beside robot 2
        for t, q in zip((0.5, 4.5), postures, strict=True):
            for name, v in q.items():
                pb.resetJointState(body, index[name], v, physicsClientId=cid)
            crowd.update(t)
            r = scanner.scan()
            # which link each beam hit: the arm's links are those that are not a base
            rays = pb.rayTestBatch(scanner._ray_from, scanner._ray_to, physicsClientId=cid)
            hit_link = np.array([link_names.get(h[1], "") if h[0] == body else "" for h in rays])
            scans.append((r, scanner.last_hit_bodies.copy(), hit_link))
    finally:
        pb.disconnect(cid)
    pose = scanner.params()["scanner_pose"]
    a = scanner.angles + pose[3]
    bases_only = _mask(None)  # before any joint state only the bases are known
    for k, ((r, hit, hit_link), q) in enumerate(zip(scans, postures, strict=True)):
        mask = _mask(q)
        xy = np.stack([pose[0] + r * np.cos(a), pose[1] + r * np.sin(a)], axis=1)
        on_robot = hit == body
        arm = on_robot & (hit_link != "") & ~np.char.endswith(hit_link.astype(str), "base_link")
        assert mask.covers(xy[on_robot], pose[2]).all()
        assert bases_only.covers(xy[on_robot & ~arm], pose[2]).all()
        assert not bases_only.covers(xy[arm], pose[2]).any()
        if k == 0:
            assert arm.sum() >= 3  # the low arm really is in the scan plane
        else:
            on_legs = np.isin(hit, list(legs))
            assert on_legs.sum() >= 5
            d_legs = mask.distance(xy[on_legs], pose[2])
            assert d_legs.min() > 0.2, d_legs.min()  # the legs' surfaces are 0.3 m from the column


def _track(scans, mask: RobotMask | None, regions=()):
    times, ranges, params, truth = scans
    trk = PeopleTracker(TrackerConfig(scanner_pose=tuple(params["scanner_pose"]), ignore_regions=regions))
    trk.set_robot_mask(mask)
    errors = []
    for k, t in enumerate(times):
        out = trk.step(float(t), ranges[k], params["angle_min"], params["angle_increment"], params["range_min"],
                       params["range_max"], params["angle_max"])
        if t > 6.0:  # standing there since about 4 s
            gt = np.array(truth[k][1])
            errors.append(min((np.linalg.norm(tr.position - gt) for tr in out.tracks), default=np.inf))
    return np.array(errors)


def test_a_person_standing_0_3_m_from_a_robot_base_is_tracked(tmp_path):
    scans = people.simulate_scans(_scenario(tmp_path, 0.3, 14.0), 14.0)
    errors = _track(scans, _mask(_posture()))
    assert np.mean(errors < 0.3) >= 0.95, f"tracked in {np.mean(errors < 0.3):.2f} of the scans"
    # the former world circles around the bases (radius 0.65 m at robot 2) hid this person
    circles = ((0.0, 0.0, 0.45), (2.3, 0.0, 0.65))
    assert np.mean(_track(scans, None, circles) < 0.3) < 0.1


def test_the_plate_robot_1_carries_through_the_scan_plane_is_masked():
    """Robot 1 turned and bent far over (a posture a held-out cell reached while it retreated from people)
    lowers the workpiece plate through the scanner's plane. The plate is a mesh the sim builds, not part of
    the arms' URDF: the description the sim publishes carries its bounding cylinder, and the robot mask
    built from that description covers every beam the plate returns (the arms' URDF alone covers none of
    them: they looked like a person at robot 1's flange), while a point 0.5 m from the plate stays seen."""
    from itasc_sim_bridge.scene import Scene

    robot1 = [1.405, 1.389, -0.891, 1.225, -1.243, -0.263]
    with Scene({"people_scenario": "none"}, cameras=False, environment=False) as scene:
        q = nominal_posture()
        q[:6] = robot1
        scene.set_joint_positions(q)
        r = scene.scan()
        on_plate = scene.scanner.last_hit_bodies == scene.workpiece_body
        pose = scene.scanner.params()["scanner_pose"]
        a = scene.scanner.angles + pose[3]
        published = scene.nominal_urdf
    r = np.where(np.isfinite(r), r, 0.0)  # beams without a return: not on the plate either
    xy = np.stack([pose[0] + r * np.cos(a), pose[1] + r * np.sin(a)], axis=1)
    assert on_plate.sum() >= 2  # the plate really is in the scan plane (a leg-sized run of beams)
    names, positions = joint_names(), q.tolist()
    mask, arms = RobotMask(published), RobotMask(build_cell_urdf())
    mask.set_joint_positions(names, positions)
    arms.set_joint_positions(names, positions)
    assert mask.covers(xy[on_plate], pose[2]).all()
    assert not arms.covers(xy[on_plate], pose[2]).any()
    beside = xy[on_plate].mean(axis=0) + np.array([0.0, -0.5])  # towards the scanner, where people walk
    assert not mask.covers(beside[None], pose[2]).any()


def test_skipping_links_far_from_the_scan_plane_keeps_every_distance_within_reach():
    """``distance(within=...)`` equals the distance to the nearest of all links wherever that is within
    reach, and is beyond reach elsewhere."""
    rng = np.random.default_rng(3)
    checked = 0
    for q in (_posture(), _posture(LOW_ARM)):
        mask = _mask(q)
        poses = mask._shape_poses()
        # points about each link: the arms' shapes are small and lie far apart
        xy = (poses[:, None, :2, 3] + rng.normal(0.0, 0.25, size=(len(poses), 400, 2))).reshape(-1, 2)
        for z in np.linspace(0.0, 1.9, 39):
            p = np.column_stack([xy, np.full(len(xy), z)])
            full = np.min([surface_distance((p - T[:3, 3]) @ T[:3, :3], s)
                           for s, T in zip(mask.shapes, poses, strict=True)], axis=0)
            near = full <= 0.2
            culled = mask.distance(xy, z, within=0.2)
            np.testing.assert_allclose(culled[near], full[near], atol=1e-12)
            assert (culled[~near] > 0.2).all()
            checked += int(near.sum())
    assert checked > 10000
