"""Evaluation harness: camera-2 images rendered by PyBullet along the sim's workpiece contour.

Used by tests/vision and benchmarks/vision.py, never by the node. The scene is
a PyBullet DIRECT world with the room (:mod:`itasc_sim_bridge.environment`),
robot 1 at its nominal posture holding the sim's plate
(:func:`itasc_sim_bridge.workpiece.plate_mesh`, placed at the ``workpiece``
frame of the cell URDF) and the probe, a cylinder of radius ``R``. Camera 2 is
posed as on robot 2's tool (config/cell.yaml): for a contour point the probe
axis stands ``R - penetration`` outside the contour, the tool's +y points into
the material, the tool z into the plate, with an optional rotation ``yaw`` about
the probe axis (the angle error the vision measures).

Ground truth at ``contact_pixel``: its ray meets the front plane at a point
whose closest contour point gives the tangent (projected into the image with
the contract's angle convention) and the signed curvature (positive where
convex, the contour's own convention).
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .estimator import CameraModel
from .spline import wrap_line_angle


@dataclass
class Frame:
    image: np.ndarray  # HxWx3 uint8 RGB
    s: float  # arc length of the true contact point (m)
    angle: float  # ground-truth tangent line angle at contact_pixel (rad, contract convention)
    curvature: float  # ground-truth signed curvature there (1/m)
    T_world_optical: np.ndarray


def _rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _pose(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


class CameraTwoScene:
    """PyBullet DIRECT scene of the cell's camera-2 view (see the module docstring)."""

    def __init__(self, width: int = 320, height: int = 240, fov_y_deg: float = 60.0, workpiece=None):
        import pybullet as pb

        from itasc_core.description.cell import build_cell_urdf, load_cell_config, nominal_posture, pose_matrix
        from itasc_sim_bridge.environment import build_environment, load_environment_config
        from itasc_sim_bridge.workpiece import Workpiece, plate_mesh

        self.pb = pb
        self.client = pb.connect(pb.DIRECT)
        cfg = load_cell_config()
        self.probe_radius = float(cfg["probe"]["radius"])
        tools = cfg["tools"]
        # tool frame -> camera and tool -> probe tip (probe is a child of ft_sensor)
        cam = tools["camera2_optical_frame"]
        self.T_tool_optical = pose_matrix(cam["xyz"], cam["rpy"])
        T_tool_ft = pose_matrix(tools["ft_sensor"]["xyz"], tools["ft_sensor"]["rpy"])
        T_ft_probe = pose_matrix(tools["probe"]["xyz"], tools["probe"]["rpy"])
        self.T_tool_probe = T_tool_ft @ T_ft_probe
        self.probe_length = float(tools["probe"]["geometry"]["cylinder"]["length"])
        self.tip_depth = 0.01  # the probe's tip below the front plane (TASK.md section 3)
        # robot 1 only (robot 2's pose is what we set by hand); its tools ride along
        cell1 = dict(cfg)
        cell1["robots"] = {k: v for k, v in cfg["robots"].items() if k == "robot1"}
        cell1["tools"] = {k: v for k, v in tools.items() if self._on_robot1(tools, k)}
        cell1["fixed_frames"] = {}
        urdf = build_cell_urdf(cell1)
        with tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False) as f:
            f.write(urdf)
            path = f.name
        self.robot = pb.loadURDF(path, useFixedBase=True, physicsClientId=self.client)
        Path(path).unlink(missing_ok=True)
        names = {pb.getJointInfo(self.robot, j, physicsClientId=self.client)[1].decode():
                 j for j in range(pb.getNumJoints(self.robot, physicsClientId=self.client))}
        links = {pb.getJointInfo(self.robot, j, physicsClientId=self.client)[12].decode():
                 j for j in range(pb.getNumJoints(self.robot, physicsClientId=self.client))}
        q = nominal_posture(cfg)
        for i in range(6):
            pb.resetJointState(self.robot, names[f"robot1_joint_{i + 1}"], float(q[i]), physicsClientId=self.client)
        st = pb.getLinkState(self.robot, links["workpiece"], computeForwardKinematics=True,
                             physicsClientId=self.client)
        self.T_world_wp = _pose(np.array(pb.getMatrixFromQuaternion(st[5])).reshape(3, 3), np.array(st[4]))
        build_environment(self.client, load_environment_config())
        if workpiece is None:
            wp_yaml = Path(__file__).resolve().parents[3] / "config" / "workpiece.yaml"
            workpiece = Workpiece.from_yaml(wp_yaml) if wp_yaml.exists() else Workpiece(
                __import__("itasc_sim_bridge.workpiece", fromlist=["Contour"]).Contour.random(seed=0))
        self.workpiece = workpiece
        self.contour = workpiece.contour
        verts, normals, idx = plate_mesh(workpiece)
        vis = pb.createVisualShape(pb.GEOM_MESH, vertices=verts.tolist(), indices=idx.tolist(),
                                   normals=normals.tolist(), rgbaColor=list(workpiece.rgba),
                                   physicsClientId=self.client)
        quat = self._quat(self.T_world_wp[:3, :3])
        self.plate = pb.createMultiBody(baseMass=0, baseVisualShapeIndex=vis,
                                        basePosition=self.T_world_wp[:3, 3].tolist(),
                                        baseOrientation=quat, physicsClientId=self.client)
        pvis = pb.createVisualShape(pb.GEOM_CYLINDER, radius=self.probe_radius, length=self.probe_length,
                                    rgbaColor=[0.85, 0.85, 0.85, 1.0], physicsClientId=self.client)
        self.probe = pb.createMultiBody(baseMass=0, baseVisualShapeIndex=pvis, physicsClientId=self.client)
        self.width, self.height, self.fov_y = width, height, fov_y_deg
        self.camera = CameraModel.from_fov(width, height, fov_y_deg)
        self._sim_camera = None
        try:
            from itasc_sim_bridge.sensors.camera import Camera  # the sim's own renderer, once it exists

            self._sim_camera = Camera(self.client, width, height, fov_y_deg)
            k = self._sim_camera.intrinsics()
            self.camera = _camera_from_intrinsics(k, width, height, self.camera)
        except Exception:  # noqa: BLE001 - any failure: fall back to the direct PyBullet render below
            self._sim_camera = None

    @staticmethod
    def _on_robot1(tools: dict, name: str) -> bool:
        parent = tools[name]["parent"]
        while parent in tools:
            parent = tools[parent]["parent"]
        return parent.startswith("robot1_")

    def _quat(self, R: np.ndarray) -> list[float]:
        from scipy.spatial.transform import Rotation

        return Rotation.from_matrix(R).as_quat().tolist()

    def close(self) -> None:
        if self.client is not None:
            self.pb.disconnect(self.client)
            self.client = None

    def __enter__(self) -> CameraTwoScene:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- poses -------------------------------------------------------------------
    @property
    def working_distance(self) -> float:
        # camera at tool z 0.06, front plane at tip - tip_depth
        return float(self.T_tool_probe[2, 3] - self.tip_depth - self.T_tool_optical[2, 3])

    def contact_pixel(self) -> np.ndarray:
        """Where the undeformed probe side at the front plane appears: the node's default contact_pixel."""
        p_tool = np.array([0.0, self.probe_radius, self.T_tool_probe[2, 3] - self.tip_depth, 1.0])
        p_opt = np.linalg.inv(self.T_tool_optical) @ p_tool
        return self.camera.project(p_opt[:3])

    def tool_pose(self, s: float, penetration: float = 0.0, yaw: float = 0.0) -> np.ndarray:
        """T_world_tool with the probe touching the contour at arc length ``s``."""
        c = self.contour.point(s)
        n = self.contour.normal(s)  # out of the material
        axis_xy = c + n * (self.probe_radius - penetration)
        z = np.array([0.0, 0.0, -1.0])
        y = np.array([-n[0], -n[1], 0.0])
        x = np.cross(y, z)
        R = np.column_stack([x, y, z]) @ _rot_z(yaw)
        front_to_tool = self.T_tool_probe[2, 3] - self.tip_depth
        T_wp_tool = _pose(R, np.array([axis_xy[0], axis_xy[1], front_to_tool]))
        return self.T_world_wp @ T_wp_tool

    def ground_truth(self, T_world_optical: np.ndarray, contact_pixel: np.ndarray) -> tuple[float, float, float]:
        """(s, angle, curvature) of the contour at ``contact_pixel``'s ray (contract conventions)."""
        cam = self.camera
        ray = np.array([(contact_pixel[0] - cam.cx) / cam.fx, (contact_pixel[1] - cam.cy) / cam.fy, 1.0])
        T_wp_opt = np.linalg.inv(self.T_world_wp) @ T_world_optical
        o, d = T_wp_opt[:3, 3], T_wp_opt[:3, :3] @ ray
        p = o + d * (-o[2] / d[2])  # on the front plane z = 0
        s, _ = self.contour.closest(p[:2])
        t = np.array([*self.contour.tangent(s), 0.0])
        t_opt = T_wp_opt[:3, :3].T @ t
        angle = float(wrap_line_angle(np.arctan2(t_opt[1], t_opt[0])))
        return float(s), angle, float(self.contour.curvature(s))

    def render(self, T_world_optical: np.ndarray) -> np.ndarray:
        if self._sim_camera is not None:
            return np.ascontiguousarray(self._sim_camera.render(T_world_optical)[..., :3])
        pb = self.pb
        eye = T_world_optical[:3, 3]
        fwd = T_world_optical[:3, 2]
        up = -T_world_optical[:3, 1]
        view = pb.computeViewMatrix(eye.tolist(), (eye + fwd).tolist(), up.tolist())
        proj = pb.computeProjectionMatrixFOV(self.fov_y, self.width / self.height, 0.01, 20.0)
        _, _, rgba, _, _ = pb.getCameraImage(self.width, self.height, view, proj, renderer=pb.ER_TINY_RENDERER,
                                             physicsClientId=self.client)
        return np.ascontiguousarray(np.reshape(rgba, (self.height, self.width, 4))[..., :3]).astype(np.uint8)

    def frame(self, s: float, penetration: float = 0.0, yaw: float = 0.0,
              contact_pixel: np.ndarray | None = None) -> Frame:
        T_tool = self.tool_pose(s, penetration, yaw)
        T_probe = T_tool @ self.T_tool_probe
        centre = T_probe @ np.array([0.0, 0.0, -0.5 * self.probe_length, 1.0])
        self.pb.resetBasePositionAndOrientation(self.probe, centre[:3].tolist(), self._quat(T_probe[:3, :3]),
                                                physicsClientId=self.client)
        T_opt = T_tool @ self.T_tool_optical
        img = self.render(T_opt)
        cp = self.contact_pixel() if contact_pixel is None else contact_pixel
        s_gt, angle, kappa = self.ground_truth(T_opt, cp)
        return Frame(img, s_gt, angle, kappa, T_opt)


def _camera_from_intrinsics(k, width: int, height: int, fallback: CameraModel) -> CameraModel:
    """Accept a mapping with ``K``, a 3x3 K, a (fx, fy, cx, cy) tuple, or an object with those attributes."""
    if isinstance(k, dict) and "K" in k:
        k = k["K"]
    try:
        K = np.asarray(k, dtype=np.float64)
        if K.shape == (3, 3):
            return CameraModel(width, height, K[0, 0], K[1, 1], K[0, 2], K[1, 2])
        if K.shape == (4,):
            return CameraModel(width, height, *K.tolist())
    except (TypeError, ValueError):
        pass
    if all(hasattr(k, a) for a in ("fx", "fy", "cx", "cy")):
        return CameraModel(width, height, float(k.fx), float(k.fy), float(k.cx), float(k.cy))
    return fallback


# -- degradations (tests: noise, blur, lighting change) ---------------------------------
def add_noise(image: np.ndarray, sigma: float, rng: np.random.Generator) -> np.ndarray:
    return np.clip(image.astype(np.float32) + rng.normal(0.0, sigma, image.shape), 0, 255).astype(np.uint8)


def blur(image: np.ndarray, sigma: float) -> np.ndarray:
    import cv2

    return cv2.GaussianBlur(image, (0, 0), sigma)


def lighting(image: np.ndarray, gain: float, gradient: float = 0.0) -> np.ndarray:
    """Global gain and a left-to-right brightness ramp (a light source moving with the camera)."""
    h, w = image.shape[:2]
    ramp = 1.0 + gradient * (np.linspace(-0.5, 0.5, w)[None, :, None])
    return np.clip(image.astype(np.float32) * gain * ramp, 0, 255).astype(np.uint8)


@dataclass
class Scores:
    angle_rms_deg: float
    curvature_median_rel: float  # where |kappa| > 2 1/m
    curvature_median_abs_low: float  # where |kappa| <= 2 1/m (1/m); nan if none
    curvature_max_abs_low: float
    output_fraction: float
    n: int


def score(estimates: list, frames: list[Frame], high: float = 2.0) -> Scores:
    """Angle RMS, curvature errors as issue 5 defines them, fraction of frames with output."""
    pairs = [(e, f) for e, f in zip(estimates, frames, strict=True) if e is not None]
    if not pairs:
        return Scores(float("nan"), float("nan"), float("nan"), float("nan"), 0.0, len(frames))
    da = np.array([float(wrap_line_angle(e.angle - f.angle)) for e, f in pairs])
    k_est = np.array([e.curvature for e, _ in pairs])
    k_gt = np.array([f.curvature for _, f in pairs])
    hi = np.abs(k_gt) > high
    rel = np.abs(k_est[hi] - k_gt[hi]) / np.abs(k_gt[hi])
    low = np.abs(k_est[~hi] - k_gt[~hi])
    return Scores(
        angle_rms_deg=float(np.degrees(np.sqrt(np.mean(da ** 2)))),
        curvature_median_rel=float(np.median(rel)) if rel.size else float("nan"),
        curvature_median_abs_low=float(np.median(low)) if low.size else float("nan"),
        curvature_max_abs_low=float(np.max(low)) if low.size else float("nan"),
        output_fraction=len(pairs) / len(frames),
        n=len(frames),
    )
