"""The rendered camera against its pinhole model: known points land on the pixels
``K`` predicts, intrinsics agree with the rendering, camera 1 on the nominal cell
sees a person's head where the projection says. Real PyBullet rendering."""

from __future__ import annotations

import colorsys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pybullet as p
import pytest
from scipy.spatial.transform import Rotation

from itasc_sim_bridge.environment import build_environment, load_environment_config
from itasc_sim_bridge.people import SKIN_RGBA, People, PeopleScenario, load_nominal_cell
from itasc_sim_bridge.sensors.camera import Camera

PEOPLE_DIR = Path(__file__).resolve().parents[2] / "config" / "people"
BODY_MASK = (1 << 24) - 1


@pytest.fixture
def client() -> Iterator[int]:
    cid = p.connect(p.DIRECT)
    yield cid
    p.disconnect(cid)


def sphere(client: int, centre: np.ndarray, radius: float = 0.02, rgba=(1.0, 0.0, 0.0, 1.0)) -> int:
    vis = p.createVisualShape(p.GEOM_SPHERE, radius=radius, rgbaColor=list(rgba), physicsClientId=client)
    return p.createMultiBody(0.0, -1, vis, centre.tolist(), physicsClientId=client)


def pose(rpy, xyz) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
    T[:3, 3] = xyz
    return T


def hue_deg(rgb: np.ndarray) -> float:
    return 360.0 * colorsys.rgb_to_hsv(*(np.asarray(rgb, dtype=float) / 255.0))[0]


def test_intrinsics_are_a_consistent_camera_info(client: int) -> None:
    cam = Camera(client, width=320, height=240, fov_y_deg=50.0)
    info = cam.intrinsics()
    K = info["K"]
    assert K[1, 1] == pytest.approx(120.0 / np.tan(np.radians(25.0)))
    assert K[0, 0] == K[1, 1] and K[0, 1] == 0.0
    assert (K[0, 2], K[1, 2]) == (159.5, 119.5)
    np.testing.assert_array_equal(info["P"][:, :3], K)
    np.testing.assert_array_equal(info["P"][:, 3], 0.0)
    np.testing.assert_array_equal(info["D"], np.zeros(5))
    assert info["distortion_model"] == "plumb_bob"
    assert (info["width"], info["height"]) == (320, 240)


@pytest.mark.parametrize(("width", "height", "fov"), [(320, 240, 50.0), (641, 479, 35.0)])
def test_known_points_render_where_the_pinhole_model_says(client: int, width: int, height: int, fov: float) -> None:
    cam = Camera(client, width=width, height=height, fov_y_deg=fov, noise_std=0.0)
    T = pose([0.3, -0.2, 0.5], [0.2, 0.1, 0.3])  # an arbitrary tilted camera
    # points given in the optical frame: right (+x) and down (+y) of the axis at various depths
    local = [[0.0, 0.0, 1.5], [0.3, 0.2, 1.5], [-0.25, 0.2, 1.2], [0.35, -0.22, 1.0], [-0.4, -0.3, 2.0]]
    bodies = []
    for q in local:
        bodies.append((sphere(client, T[:3, :3] @ np.array(q) + T[:3, 3]), np.array(q)))
    cam.render(T)
    seg = cam.last_segmentation
    for body, q in bodies:
        u, v = cam.project(T, T[:3, :3] @ q + T[:3, 3])
        K = cam.K
        assert (u, v) == pytest.approx((K[0, 0] * q[0] / q[2] + K[0, 2], K[1, 1] * q[1] / q[2] + K[1, 2]))
        rows, cols = np.nonzero((seg & BODY_MASK) == body)
        assert len(rows) > 10
        # the centroid of a small sphere's image is its centre's projection (perspective bias << 0.1 px)
        assert cols.mean() == pytest.approx(u, abs=0.25)
        assert rows.mean() == pytest.approx(v, abs=0.25)
        # and the depth buffer gives its front surface's distance along the axis
        depth = cam.last_depth[int(round(v)), int(round(u))]
        assert depth == pytest.approx(q[2] - 0.02, abs=0.005)


def test_points_behind_the_camera_do_not_project(client: int) -> None:
    cam = Camera(client)
    u, v = cam.project(np.eye(4), np.array([[0.0, 0.0, -1.0], [0.1, 0.0, 1.0]]))
    assert np.isnan(u[0]) and np.isnan(v[0])
    assert u[1] == pytest.approx(cam.K[0, 2] + 0.1 * cam.K[0, 0])


def test_noise_is_seeded(client: int) -> None:
    sphere(client, np.array([0.0, 0.0, 1.0]), radius=0.2)
    T = np.eye(4)
    clean = Camera(client, noise_std=0.0).render(T)
    np.testing.assert_array_equal(clean, Camera(client, noise_std=0.0).render(T))
    a = Camera(client, noise_std=3.0, seed=1).render(T)
    b = Camera(client, noise_std=3.0, seed=1).render(T)
    c = Camera(client, noise_std=3.0, seed=2).render(T)
    assert a.dtype == np.uint8 and a.shape == (240, 320, 3)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    err = a.astype(float) - clean
    interior = (clean > 10) & (clean < 245)  # away from clipping at 0 and 255
    assert err[interior].std() == pytest.approx(3.0, rel=0.1)


def test_bad_arguments_are_rejected(client: int) -> None:
    with pytest.raises(ValueError, match="4x4"):
        Camera(client).render(np.eye(3))
    with pytest.raises(ValueError, match="finite"):
        Camera(client).project(np.full((4, 4), np.inf), np.zeros(3))
    with pytest.raises(ValueError, match="near"):
        Camera(client, near=1.0, far=0.5)
    with pytest.raises(ValueError, match="fov"):
        Camera(client, fov_y_deg=190.0)


def test_camera1_on_the_nominal_cell_sees_a_persons_head(client: int) -> None:
    build_environment(client, load_environment_config())
    cell = load_nominal_cell(client)
    link = {p.getJointInfo(cell, j, physicsClientId=client)[12].decode(): j for j in range(p.getNumJoints(cell))}
    state = p.getLinkState(cell, link["camera1_optical_frame"], computeForwardKinematics=True, physicsClientId=client)
    T = np.eye(4)
    T[:3, :3] = np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)
    T[:3, 3] = state[4]
    # camera 1 looks along -y_world, towards the people (config/cell.yaml)
    assert T[:3, 2] == pytest.approx([0.0, -1.0, 0.0], abs=1e-6)
    people = People(client, PeopleScenario.from_yaml(PEOPLE_DIR / "experiment1.yaml"), seed=0)
    people.update(4.0)  # person 2 crosses in front of the robot (y = -2.0, x about 0.7)
    cam = Camera(client, noise_std=0.0)
    img = cam.render(T)
    i = people.present_ids.index(2)
    u, v = cam.project(T, people.head_positions()[i])
    assert 0 <= u < cam.width and 0 <= v < cam.height
    r, c = int(round(v)), int(round(u))
    assert (cam.last_segmentation[r, c] & BODY_MASK) == people.body_ids(2)["head"]
    # shading scales the skin colour's brightness, not its hue
    skin_hue = hue_deg(255.0 * np.array(SKIN_RGBA[:3]))
    assert hue_deg(img[r, c]) == pytest.approx(skin_hue, abs=6.0)
    assert img[r, c].max() > 60
    # with the person gone, that pixel shows the room behind
    people.scenario.persons[1].leave = 5.0
    people.update(6.0)
    img = cam.render(T)
    assert (cam.last_segmentation[r, c] & BODY_MASK) != people.body_ids(2)["head"]
    assert abs(hue_deg(img[r, c]) - skin_hue) > 6.0 or img[r, c].std() < 5.0


def test_room_faces_render_from_inside_with_their_colours(client: int) -> None:
    cfg = load_environment_config()
    ids = build_environment(client, cfg)
    cam = Camera(client, noise_std=0.0)
    names = ["floor"] + [w["name"] for w in cfg["walls"]]
    centre = np.array([1.0, -1.25, 1.2])
    # look from the room's middle at each wall and down at the floor
    views = {
        "floor": (pose([np.pi, 0.0, 0.0], centre), "floor"),
        "wall_back": (pose([-np.pi / 2, 0.0, 0.0], centre), "wall_back"),
        "wall_front": (pose([-np.pi / 2, 0.0, np.pi], centre), "wall_front"),
        "wall_left": (pose([-np.pi / 2, 0.0, np.pi / 2], centre), "wall_left"),
        "wall_right": (pose([-np.pi / 2, 0.0, -np.pi / 2], centre), "wall_right"),
    }
    specs = {"floor": cfg["floor"], **{w["name"]: w for w in cfg["walls"]}}
    for name, (T, expected) in views.items():
        img = cam.render(T)
        seg = cam.last_segmentation[120, 160] & BODY_MASK
        assert seg == ids[names.index(expected)], name
        # lit from the front, the face shows its own colour (shading only scales it)
        rgb = img[120, 160].astype(float)
        albedo = 255.0 * np.asarray(specs[name]["rgba"][:3])
        ratio = rgb / albedo
        assert ratio.max() - ratio.min() < 0.1 and ratio.min() > 0.3, (name, rgb, albedo)
