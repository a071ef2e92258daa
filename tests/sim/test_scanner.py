"""The laser scanner against known geometry: the room of config/environment.yaml,
posts, a person's leg, and nothing at all (``+inf``). Real PyBullet ray casts."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pybullet as p
import pytest

from itasc_core.description.cell import load_cell_config, pose_matrix
from itasc_sim_bridge.environment import build_environment, load_environment_config
from itasc_sim_bridge.people import People, PeopleScenario
from itasc_sim_bridge.sensors.laser_scanner import LaserScanner


@pytest.fixture
def client() -> Iterator[int]:
    cid = p.connect(p.DIRECT)
    yield cid
    p.disconnect(cid)


@pytest.fixture(scope="module")
def env_cfg() -> dict:
    return load_environment_config()


def scanner_pose() -> np.ndarray:
    spec = load_cell_config()["fixed_frames"]["laser_scanner"]
    return pose_matrix(spec["xyz"], spec["rpy"])


def beam_towards(scanner: LaserScanner, xy_world: np.ndarray) -> int:
    """Index of the beam closest to the direction of a world point."""
    T = scanner.T_world_scanner
    local = np.linalg.inv(T) @ np.array([xy_world[0], xy_world[1], T[2, 3], 1.0])
    angle = np.arctan2(local[1], local[0])
    return int(round((angle - scanner.angle_min) / scanner.angle_increment))


def beam_angle_world(scanner: LaserScanner, i: int) -> np.ndarray:
    a = scanner.angle_min + i * scanner.angle_increment
    return scanner.T_world_scanner[:3, :3] @ np.array([np.cos(a), np.sin(a), 0.0])


def test_laserscan_fields_are_consistent(client: int) -> None:
    s = LaserScanner(client, scanner_pose())
    assert s.n_beams == 361
    assert s.angle_min == pytest.approx(-np.pi / 2)
    assert s.angle_max == pytest.approx(np.pi / 2)
    assert s.angle_min + (s.n_beams - 1) * s.angle_increment == pytest.approx(s.angle_max)
    prm = s.params()
    assert prm["frame_id"] == "laser_scanner"
    assert prm["scanner_pose"] == pytest.approx([1.0, -3.5, 0.30, np.pi / 2])
    # beam 0 is the clockwise end: scanner -y, which is world +x for a scanner facing +y
    assert beam_angle_world(s, 0) == pytest.approx([1.0, 0.0, 0.0], abs=1e-9)
    assert beam_angle_world(s, 180) == pytest.approx([0.0, 1.0, 0.0], abs=1e-9)


def test_empty_world_gives_inf(client: int) -> None:
    ranges = LaserScanner(client, scanner_pose()).scan()
    assert ranges.shape == (361,)
    assert np.all(np.isposinf(ranges))


def test_walls_and_posts_at_their_known_distances(client: int, env_cfg: dict) -> None:
    build_environment(client, env_cfg)
    s = LaserScanner(client, scanner_pose(), noise_std=0.0)
    ranges = s.scan()
    origin = s.T_world_scanner[:3, 3]
    walls = {w["name"]: w for w in env_cfg["walls"]}
    # the end beams run along the scanner's y axis to the side walls' inner faces
    right = walls["wall_right"]["centre"][0] - 0.5 * walls["wall_right"]["size"][0]
    left = walls["wall_left"]["centre"][0] + 0.5 * walls["wall_left"]["size"][0]
    assert ranges[0] == pytest.approx(right - origin[0], abs=2e-3)
    assert ranges[-1] == pytest.approx(origin[0] - left, abs=2e-3)
    # straight ahead (x = 1.0): nothing until the back wall
    back = walls["wall_back"]["centre"][1] - 0.5 * walls["wall_back"]["size"][1]
    assert ranges[180] == pytest.approx(back - origin[1], abs=2e-3)
    # a beam through a post's axis stops at its surface
    for post in env_cfg["posts"]:
        xy = np.asarray(post["xy"], dtype=float)
        i = beam_towards(s, xy)
        d = beam_angle_world(s, i)[:2]
        rel = xy - origin[:2]
        along = rel @ d
        miss = abs(rel[0] * d[1] - rel[1] * d[0])
        expected = along - np.sqrt(post["radius"] ** 2 - miss**2)
        assert ranges[i] == pytest.approx(expected, abs=2e-3), post["name"]


def test_a_standing_leg_at_its_known_position(client: int) -> None:
    scenario = PeopleScenario.from_dict(
        {"persons": [{"id": 7, "heading": 0.0, "leg_radius": 0.06, "leg_spacing": 0.3, "sway": 0.0,
                      "path": [{"xy": [2.0, 0.0]}]}]}
    )
    people = People(client, scenario, seed=0)
    people.update(1.0)
    # scanner at the origin facing +x; the person faces +x too, so its legs are at y = +-0.15
    s = LaserScanner(client, pose_matrix([0.0, 0.0, 0.3], [0.0, 0.0, 0.0]), noise_std=0.0)
    ranges = s.scan()
    for y_leg in (0.15, -0.15):
        i = beam_towards(s, np.array([2.0, y_leg]))
        d = beam_angle_world(s, i)[:2]
        miss = abs(2.0 * d[1] - y_leg * d[0])
        expected = np.array([2.0, y_leg]) @ d - np.sqrt(0.06**2 - miss**2)
        assert ranges[i] == pytest.approx(expected, abs=2e-3)
    # between the legs the beam passes through to infinity (nothing else in this world)
    assert np.isposinf(ranges[beam_towards(s, np.array([2.0, 0.0]))])


def test_noise_is_seeded_gaussian_and_reproducible(client: int, env_cfg: dict) -> None:
    build_environment(client, env_cfg)
    clean = LaserScanner(client, scanner_pose(), noise_std=0.0).scan()
    a = LaserScanner(client, scanner_pose(), noise_std=0.01, seed=3)
    b = LaserScanner(client, scanner_pose(), noise_std=0.01, seed=3)
    c = LaserScanner(client, scanner_pose(), noise_std=0.01, seed=4)
    scans_a = np.array([a.scan() for _ in range(20)])
    scans_b = np.array([b.scan() for _ in range(20)])
    np.testing.assert_array_equal(scans_a, scans_b)
    assert not np.array_equal(scans_a, np.array([c.scan() for _ in range(20)]))
    hit = np.isfinite(clean)
    err = scans_a[:, hit] - clean[hit]
    assert abs(err.mean()) < 0.002
    assert 0.008 < err.std() < 0.012
    # infinite stays infinite: noise does not invent returns
    assert np.all(np.isposinf(scans_a[:, ~hit]))


def test_spurious_returns_and_dropouts_are_seeded_and_leave_the_noise_alone(client: int, env_cfg: dict) -> None:
    build_environment(client, env_cfg)
    clean = LaserScanner(client, scanner_pose(), noise_std=0.0).scan()
    plain = LaserScanner(client, scanner_pose(), noise_std=0.01, seed=3)
    make = lambda seed: LaserScanner(  # noqa: E731
        client, scanner_pose(), noise_std=0.01, seed=seed, spurious_rate=2.0, dropout_probability=0.01
    )
    a, b, c = make(3), make(3), make(4)
    n = 400
    scans_plain = np.array([plain.scan() for _ in range(n)])
    scans_a = np.array([a.scan() for _ in range(n)])
    np.testing.assert_array_equal(scans_a, np.array([b.scan() for _ in range(n)]))
    assert not np.array_equal(scans_a, np.array([c.scan() for _ in range(n)]))
    changed = scans_a != scans_plain
    # the range noise is the same stream: only the clutter's beams differ from the plain scanner's
    dropped = changed & np.isposinf(scans_a)
    spurious = changed & np.isfinite(scans_a)
    assert dropped.sum() / dropped.size == pytest.approx(0.01, rel=0.15)
    assert spurious.sum(axis=1).mean() == pytest.approx(2.0, rel=0.15)
    # a spurious return lies in front of what the beam would have hit, anywhere in the field of view
    far = np.where(np.isfinite(clean), clean, a.range_max)[None, :].repeat(n, axis=0)
    assert np.all(scans_a[spurious] >= a.range_min) and np.all(scans_a[spurious] <= far[spurious] + 0.05)
    beams = np.flatnonzero(spurious.any(axis=0))
    assert beams.min() < 0.1 * a.n_beams and beams.max() > 0.9 * a.n_beams
    # off by default: the scanner is as it was
    assert LaserScanner(client, scanner_pose()).spurious_rate == 0.0


def test_scanner_rejects_bad_configuration(client: int) -> None:
    with pytest.raises(ValueError, match="4x4"):
        LaserScanner(client, np.eye(3))
    with pytest.raises(ValueError, match="finite"):
        LaserScanner(client, np.full((4, 4), np.nan))
    with pytest.raises(ValueError, match="n_beams"):
        LaserScanner(client, np.eye(4), n_beams=1)
    with pytest.raises(ValueError, match="range_min"):
        LaserScanner(client, np.eye(4), range_min=9.0, range_max=8.0)
    with pytest.raises(ValueError, match="spurious_rate"):
        LaserScanner(client, np.eye(4), spurious_rate=-1.0)
    with pytest.raises(ValueError, match="dropout_probability"):
        LaserScanner(client, np.eye(4), dropout_probability=1.5)


def test_scene_passes_the_clutter_parameters_to_its_scanner() -> None:
    from itasc_sim_bridge.scene import Scene

    prm = {"people_scenario": "none", "scan.spurious_rate": 1.5, "scan.dropout_probability": 0.02}
    with Scene(prm, cameras=False, environment=False) as scene:
        assert scene.scanner.spurious_rate == 1.5
        assert scene.scanner.dropout_probability == 0.02
