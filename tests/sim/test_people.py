"""Scripted people: paths and timing, legs that swing with the gait as the
scanner sees them, presence, determinism, the scenario files and the headless
scan simulation the tracker is evaluated with. Real PyBullet ray casts."""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pybullet as p
import pytest

from itasc_core.description.cell import pose_matrix
from itasc_sim_bridge.environment import load_environment_config
from itasc_sim_bridge.people import (
    People,
    PeopleScenario,
    body_poses,
    leg_angle_amplitude,
    load_nominal_cell,
    simulate_scan_run,
    simulate_scans,
)
from itasc_sim_bridge.sensors.laser_scanner import LaserScanner

PEOPLE_DIR = Path(__file__).resolve().parents[2] / "config" / "people"
SCENARIOS = sorted(PEOPLE_DIR.glob("*.yaml"))


@pytest.fixture
def client() -> Iterator[int]:
    cid = p.connect(p.DIRECT)
    yield cid
    p.disconnect(cid)


def walker(speed: float = 1.0, **extra) -> PeopleScenario:
    """One person walking along +y at x = 1.5, through y = 0 at t = 2 s."""
    spec = {"id": 1, "gait_frequency": 0.9, "hip_height": 0.9, "leg_radius": 0.06, "leg_spacing": 0.2}
    spec.update(extra)
    spec["path"] = [{"xy": [1.5, -2.0 * speed]}, {"xy": [1.5, 4.0], "speed": speed}]
    return PeopleScenario.from_dict({"persons": [spec]})


def clusters(scanner: LaserScanner, ranges: np.ndarray, gap: float = 0.05) -> list[np.ndarray]:
    """Hit points (world xy) grouped where consecutive hits are more than ``gap`` apart."""
    ok = np.isfinite(ranges)
    a, r = scanner.angles[ok], ranges[ok]
    local = np.stack([r * np.cos(a), r * np.sin(a), np.zeros_like(a), np.ones_like(a)])
    pts = (scanner.T_world_scanner @ local)[:2].T
    groups, current = [], [pts[0]] if len(pts) else []
    for q, prev in zip(pts[1:], pts[:-1], strict=True):
        if np.linalg.norm(q - prev) > gap:
            groups.append(np.array(current))
            current = []
        current.append(q)
    if current:
        groups.append(np.array(current))
    return groups


def test_path_timing_from_speeds_pauses_and_loops() -> None:
    sc = PeopleScenario.from_dict(
        {
            "persons": [
                {
                    "id": 4,
                    "appear": 1.0,
                    "loop": True,
                    "path": [
                        {"xy": [0.0, 0.0]},
                        {"xy": [2.0, 0.0], "speed": 0.5, "pause": 1.0},
                        {"xy": [2.0, 1.0], "t": 8.0},
                    ],
                }
            ]
        }
    )
    path = sc.persons[0].path
    # 2 m at 0.5 m/s from t = 1, a 1 s pause, 1 m by t = 8, then back to the start at the last speed
    np.testing.assert_allclose(path.times[:4], [1.0, 5.0, 6.0, 8.0])
    period = path.times[-1] - path.times[0]
    assert path.times[-1] == pytest.approx(8.0 + math.hypot(2.0, 1.0) / 0.5)
    xy, heading, speed = path.state(3.0)
    np.testing.assert_allclose(xy, [1.0, 0.0])
    assert speed == pytest.approx(0.5) and heading == pytest.approx(0.0)
    xy, heading, speed = path.state(5.5)  # paused, still facing the way it came
    np.testing.assert_allclose(xy, [2.0, 0.0])
    assert speed == 0.0 and heading == pytest.approx(0.0)
    xy, heading, speed = path.state(7.0)
    np.testing.assert_allclose(xy, [2.0, 0.5])
    assert heading == pytest.approx(np.pi / 2) and speed == pytest.approx(0.5)
    np.testing.assert_allclose(path.state(3.0 + 5 * period)[0], [1.0, 0.0], atol=1e-9)
    # the vectorised positions are the states' (before the start, on the loop, many periods on)
    t = np.array([0.0, 1.0, 3.0, 5.5, 7.0, 3.0 + 5 * period, 11.7])
    np.testing.assert_allclose(path.positions(t), [path.state(float(x))[0] for x in t], atol=1e-9)
    walk = [{"xy": [0.0, 0.0]}, {"xy": [1.0, 0.0], "t": 2.0}]
    once = PeopleScenario.from_dict({"persons": [{"id": 1, "path": walk}]})
    np.testing.assert_allclose(once.persons[0].path.positions(np.array([-1.0, 1.0, 5.0])), [[0, 0], [0.5, 0], [1, 0]])


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ({"id": 1, "path": []}, "at least one waypoint"),
        ({"id": 1, "path": [{"xy": [0, 0]}, {"xy": [1, 0]}]}, "give 't'"),
        ({"id": 1, "path": [{"xy": [0, 0]}, {"xy": [1, 0], "speed": -1}]}, "speed"),
        ({"id": 1, "path": [{"xy": [0, 0], "t": 5}, {"xy": [1, 0], "t": 2}]}, "before the previous"),
        ({"id": 1, "path": [{"xy": [0, "a"]}]}, "xy"),
        ({"id": 1, "appear": 5, "leave": 2, "path": [{"xy": [0, 0]}]}, "leaves"),
        ({"path": [{"xy": [0, 0]}]}, "id"),
    ],
)
def test_bad_scenarios_name_what_to_fix(spec: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        PeopleScenario.from_dict({"persons": [spec]})


def test_walking_legs_swing_and_the_scanner_sees_two_legs(client: int) -> None:
    people = People(client, walker(speed=1.0), seed=1)
    # scanner at the origin facing +x: the walker crosses its view 1.5 m away
    scanner = LaserScanner(client, pose_matrix([0.0, 0.0, 0.3], [0.0, 0.0, 0.0]), noise_std=0.0)
    seps, centre_err = [], []
    n_two = 0
    for t in np.arange(1.6, 2.4 + 1e-9, 0.02):  # most of one gait cycle (1 / 0.9 Hz) around y = 0
        people.update(float(t))
        groups = clusters(scanner, scanner.scan())
        torso = people.torso_positions()[1]
        assert 1 <= len(groups) <= 2
        if len(groups) == 2:
            n_two += 1
            c = [g.mean(axis=0) for g in groups]
            seps.append(abs(c[0][1] - c[1][1]))
            centre_err.append(abs(0.5 * (c[0][1] + c[1][1]) - torso[1]))
    assert n_two > 10
    # the legs hinge at the hip: at scan height they are 2 (h - z) tan(amplitude) apart at full swing
    expected = 2.0 * (0.9 - 0.3) * math.tan(leg_angle_amplitude(1.0, 0.9, 0.9))
    assert max(seps) == pytest.approx(expected, abs=0.03)
    # and they pass each other: the separation along the walk shrinks to (nearly) nothing once a step
    assert min(seps) < 0.5 * expected
    # about the torso: the far leg, partly hidden by the near one, shifts its visible centre a little
    assert max(centre_err) < 0.05


def test_standing_legs_do_not_swing_and_slow_walkers_swing_less(client: int) -> None:
    assert leg_angle_amplitude(0.0, 0.9, 0.9) == 0.0
    assert 0 < leg_angle_amplitude(0.5, 0.9, 0.9) < leg_angle_amplitude(1.2, 0.9, 0.9) < math.radians(25)
    still = PeopleScenario.from_dict(
        {"persons": [{"id": 2, "heading": 1.0, "sway": 0.0, "path": [{"xy": [1.0, 2.0]}]}]}
    )
    people = People(client, still, seed=0)
    poses = []
    for t in (0.0, 0.37, 5.2):
        people.update(t)
        bodies = people.body_ids(2)
        poses.append([p.getBasePositionAndOrientation(bodies[k], physicsClientId=client)[0] for k in People.PARTS])
    np.testing.assert_allclose(poses[0], poses[1], atol=1e-12)
    np.testing.assert_allclose(poses[0], poses[2], atol=1e-12)


def test_standing_people_sway_a_little_and_the_ground_truth_follows(client: int) -> None:
    sc = PeopleScenario.from_dict({"persons": [{"id": 3, "path": [{"xy": [1.0, 2.0]}]}]})
    assert sc.persons[0].sway == 0.015
    people = People(client, sc, seed=4)
    torso = []
    for t in np.arange(0.0, 30.0, 0.1):
        people.update(float(t))
        bodies = people.body_ids(3)
        pos, _ = p.getBasePositionAndOrientation(bodies["torso"], physicsClientId=client)
        torso.append(pos[:2])
        assert people.torso_positions()[3] == pytest.approx(pos[:2])
        # the legs stay vertical under the hips: no gait while standing
        leg_z = p.getBasePositionAndOrientation(bodies["leg_left"], physicsClientId=client)[0][2]
        assert leg_z == pytest.approx(0.5 * sc.persons[0].hip_height)
    offset = np.array(torso) - [1.0, 2.0]
    assert np.all(np.abs(offset) <= 0.015 + 1e-12)
    assert np.all(offset.std(axis=0) > 0.005)


def test_appear_and_leave(client: int) -> None:
    sc = PeopleScenario.from_dict(
        {
            "persons": [
                {"id": 1, "sway": 0.0, "path": [{"xy": [2.0, 0.0]}]},
                {"id": 2, "appear": 3.0, "leave": "end", "path": [{"xy": [2.0, 1.0]}, {"xy": [2.0, 2.0], "t": 6.0}]},
            ]
        }
    )
    people = People(client, sc, seed=0)
    scanner = LaserScanner(client, pose_matrix([0.0, 0.0, 0.3], [0.0, 0.0, 0.0]), noise_std=0.0)
    assert people.ids == [1, 2]
    for t, present in ((0.0, [1]), (3.0, [1, 2]), (5.9, [1, 2]), (6.0, [1]), (10.0, [1])):
        people.update(t)
        assert people.present(t) == present and people.present_ids == present
        heads = people.head_positions()
        assert heads.shape == (len(present), 3)
        assert heads[0] == pytest.approx([2.0, 0.0, sc.persons[0].head_height()])
        # nothing of an absent person is left in the scan plane
        hits = [g.mean(axis=0) for g in clusters(scanner, scanner.scan(), gap=0.3)]
        assert len(hits) == len(present)
    assert sc.persons[1].head_height() > 1.5


def test_same_seed_same_world_other_seed_other_gait(client: int) -> None:
    sc = walker(speed=0.8)
    scanner = LaserScanner(client, pose_matrix([0.0, 0.0, 0.3], [0.0, 0.0, 0.0]), noise_std=0.0)

    def scans(seed: int) -> np.ndarray:
        people = People(client, sc, seed=seed)
        out = []
        for t in np.arange(2.0, 3.0, 0.1):
            people.update(float(t))
            out.append(scanner.scan())
        for b in people.body_ids():
            p.removeBody(b, physicsClientId=client)
        return np.array(out)

    np.testing.assert_array_equal(scans(5), scans(5))
    assert not np.array_equal(scans(5), scans(6))


@pytest.mark.parametrize("path", SCENARIOS, ids=[s.stem for s in SCENARIOS])
def test_scenario_files_are_plausible(path: Path) -> None:
    sc = PeopleScenario.from_yaml(path)
    assert sc.persons or path.stem == "empty"
    env = load_environment_config()
    posts = [np.asarray(q["xy"], dtype=float) for q in env["posts"]]
    times = np.arange(0.0, sc.duration, 0.1)
    for ps in sc.persons:
        for t in times:
            xy, _, speed = ps.path.state(float(t))
            # walking speeds of real people, no one walking through a post
            assert speed == 0.0 or 0.5 - 1e-9 <= speed <= 1.2 + 1e-9, (ps.id, t, speed)
            if ps.present(float(t)):
                assert min(np.linalg.norm(xy - q) for q in posts) > 0.3, (ps.id, t)
                assert np.linalg.norm(xy - [1.0, -3.5]) > 0.4, (ps.id, t)
                assert -2.95 < xy[0] < 4.95 and -4.45 < xy[1] < 1.9
    # nobody walks through anybody else (torsos are 0.4 m wide)
    for a, b in itertools.combinations(sc.persons, 2):
        for t in times:
            if a.present(float(t)) and b.present(float(t)):
                gap = np.linalg.norm(a.path.state(float(t))[0] - b.path.state(float(t))[0])
                assert gap > 0.45, (a.id, b.id, t)


def test_experiment1_scenario_matches_the_paper_setup(client: int) -> None:
    sc = PeopleScenario.from_yaml(PEOPLE_DIR / "experiment1.yaml")
    assert sc.duration >= 200.0 and len(sc.persons) == 3
    times = np.arange(0.0, sc.duration, 0.05)
    states = {ps.id: np.array([ps.path.state(float(t))[0] for t in times]) for ps in sc.persons}
    speeds = {ps.id: np.array([ps.path.state(float(t))[2] for t in times]) for ps in sc.persons}
    standing = [i for i, v in speeds.items() if np.all(v == 0.0)]
    assert len(standing) == 1
    walkers = [i for i in states if i not in standing]
    # the walkers keep walking over the whole run and pause now and then
    for i in walkers:
        assert np.mean(speeds[i][-1000:] > 0.0) > 0.5
        assert np.any(speeds[i] == 0.0)
    # one of them comes to about 0.45 m of robot 1's flange (at the nominal posture): y7 >= 0.7 m must act
    cell = load_nominal_cell(client)
    link = {p.getJointInfo(cell, j, physicsClientId=client)[12].decode(): j for j in range(p.getNumJoints(cell))}
    flange = np.array(
        p.getLinkState(cell, link["robot1_tool0"], computeForwardKinematics=True, physicsClientId=client)[4][:2]
    )
    closest = {i: np.min(np.linalg.norm(states[i] - flange, axis=1)) for i in walkers}
    assert 0.4 < min(closest.values()) < 0.5
    # their paths cross: they change sides of each other
    a, b = walkers
    d = states[a] - states[b]
    assert np.min(np.linalg.norm(d, axis=1)) < 1.0
    # and one hides the other from the scanner: both on one ray (within 0.03 rad) at some times
    ra, rb = states[a] - [1.0, -3.5], states[b] - [1.0, -3.5]
    bearing = np.abs(np.arctan2(ra[:, 1], ra[:, 0]) - np.arctan2(rb[:, 1], rb[:, 0]))
    assert np.sum(bearing < 0.03) > 5


def test_simulate_scans_gives_real_scans_with_ground_truth() -> None:
    times, ranges, prm, truth = simulate_scans(PEOPLE_DIR / "experiment1.yaml", 2.0, rate=25.0, seed=2)
    assert times.shape == (50,) and ranges.shape == (50, prm["n_beams"]) and len(truth) == 50
    np.testing.assert_allclose(np.diff(times), 0.04)
    assert set(truth[0]) == {1, 2, 3}
    # every person of the ground truth has scan points (legs) within 0.3 m of its torso centre at t = 0
    T = prm["T_world_scanner"]
    a = prm["angle_min"] + prm["angle_increment"] * np.arange(prm["n_beams"])
    r = ranges[0]
    ok = np.isfinite(r)
    pts = (T @ np.stack([r * np.cos(a), r * np.sin(a), 0 * a, 1 + 0 * a]))[:2, ok].T
    for pid, xy in truth[0].items():
        assert np.min(np.linalg.norm(pts - np.asarray(xy), axis=1)) < 0.3, pid
    # same seed, same scans; another seed, other noise
    again = simulate_scans(PEOPLE_DIR / "experiment1.yaml", 2.0, rate=25.0, seed=2)[1]
    np.testing.assert_array_equal(ranges, again)
    assert not np.array_equal(ranges, simulate_scans(PEOPLE_DIR / "experiment1.yaml", 2.0, seed=3)[1])


def test_scan_run_counts_the_beams_on_each_persons_legs() -> None:
    run = simulate_scan_run(PEOPLE_DIR / "experiment1.yaml", 6.0, rate=25.0, seed=0)
    assert [set(lb) for lb in run.leg_beams] == [set(gt) for gt in run.ground_truth]
    assert all(n > 3 for n in run.leg_beams[0].values())
    for lb, r in zip(run.leg_beams, run.ranges, strict=True):
        assert sum(lb.values()) <= np.isfinite(r).sum()
    # at t = 4.5 s person 2 passes in front of person 3 on the scanner's ray x = 1 (experiment1.yaml)
    t = run.times
    hidden = np.array([lb[3] for lb in run.leg_beams])
    assert hidden[(t > 4.3) & (t < 4.7)].min() <= 1 < 5 < np.median(hidden[(t > 3.0) & (t < 6.0)])


def test_empty_scene_scans_are_the_static_background() -> None:
    times, ranges, _, truth = simulate_scans(PEOPLE_DIR / "empty.yaml", 1.0, seed=0)
    assert all(gt == {} for gt in truth)
    # only noise changes between scans of a static world
    spread = np.nanmax(np.where(np.isfinite(ranges), ranges, np.nan), axis=0) - np.nanmin(
        np.where(np.isfinite(ranges), ranges, np.nan), axis=0
    )
    assert np.all(np.isfinite(ranges) == np.isfinite(ranges[0]))
    assert np.nanmax(spread) < 0.1


def test_simulate_scans_rejects_bad_arguments(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="duration"):
        simulate_scans(PEOPLE_DIR / "crossing.yaml", -1.0)
    with pytest.raises(FileNotFoundError, match="crossing"):
        simulate_scans("no_such_scene", 1.0)
    assert simulate_scans("crossing", 0.2)[1].shape == (5, 361)
    bad = tmp_path / "bad.yaml"
    bad.write_text("persons: 3\n")
    with pytest.raises(ValueError, match="persons"):
        simulate_scans(bad, 1.0)


def test_legs_move_continuously_through_stops_and_turns() -> None:
    sc = PeopleScenario.from_dict(
        {
            "persons": [
                {
                    "id": 1,
                    "path": [
                        {"xy": [0.0, 0.0]},
                        {"xy": [3.0, 0.0], "speed": 1.2, "pause": 2.0},
                        {"xy": [3.0, 2.0], "speed": 1.2},
                        {"xy": [0.0, 2.0], "speed": 1.0, "pause": 1.0},
                        {"xy": [3.0, 2.0], "speed": 1.0},
                    ],
                }
            ]
        }
    )
    spec = sc.persons[0]
    dt = 0.01
    prev = None
    worst = 0.0
    # a right-angle turn after a pause, one without a pause, and turning round after a pause
    for t in np.arange(0.0, 16.0, dt):
        poses = body_poses(spec, float(t), phase0=0.3)
        legs = np.array([poses["leg_left"][0], poses["leg_right"][0]])
        if prev is not None:
            worst = max(worst, float(np.max(np.linalg.norm(legs - prev, axis=1))))
        prev = legs
    # a leg's centre moves at most a few times the walking speed; a jump at a stop or a turn would be 0.1 m+
    assert worst < 3.0 * 1.2 * dt
    # standing at the pause: both legs straight under the hips
    poses = body_poses(spec, 3.5, phase0=0.3)
    assert poses["leg_left"][0][2] == pytest.approx(0.5 * spec.hip_height)
