"""Evaluation harness: camera-2 images rendered by PyBullet along the sim's workpiece contour.

Used by tests/vision and benchmarks/vision.py, never by the node. The scene is
the sim's own cell (:class:`itasc_sim_bridge.scene.Scene`: both robots, the
plate, the room, camera 2 with its noise, the calibration errors), without
people. For a contour point robot 2 is posed by the sim's IK so that the probe
axis stands ``R - penetration`` outside the contour (the contact spring's 6 mm
at 30 N show as the probe biting into the plate in the image), the probe's +y
points into the material and its z into the plate, 10 mm below the front
plane, with an optional rotation ``yaw`` about the probe axis (the angle error
the vision measures).

Ground truth at ``contact_pixel``: its ray meets the front plane at a point
whose closest contour point gives the tangent (projected into the image with
the contract's angle convention) and the signed curvature (positive where
convex, the contour's own convention).
"""

from __future__ import annotations

from dataclasses import dataclass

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
    """The sim's cell (:class:`itasc_sim_bridge.scene.Scene`, no people) with robot 2 posed along the contour.

    ``params``: sim parameters (``config/sim.yaml`` names, e.g. ``camera.width``);
    the camera, its noise, the room and the calibration errors are the sim's own.
    """

    def __init__(self, params: dict | None = None):
        from itasc_sim_bridge.scene import Scene

        self.scene = Scene(params, people=False)
        sc = self.scene
        cam = sc.cameras["camera2"]
        K = np.asarray(cam.intrinsics()["K"], dtype=np.float64)
        self.camera = CameraModel(int(cam.width), int(cam.height), K[0, 0], K[1, 1], K[0, 2], K[1, 2])
        self.contour = sc.workpiece.contour
        self.probe_radius = float(sc.probe_radius)
        self.tip_depth = 0.01  # the probe's tip below the front plane (docs/reference_task.md)
        self.T_world_wp = sc.frame_pose("workpiece")
        # camera 2 in the probe frame (fixed on robot 2's tool)
        self.T_probe_optical = np.linalg.inv(sc.frame_pose("probe")) @ sc.frame_pose("camera2_optical_frame")

    def close(self) -> None:
        self.scene.close()

    def __enter__(self) -> CameraTwoScene:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _contact_in_optical(self) -> np.ndarray:
        # the undeformed probe side at the front plane, on the probe's +y (material) side
        p = np.array([0.0, self.probe_radius, -self.tip_depth, 1.0])
        return (np.linalg.inv(self.T_probe_optical) @ p)[:3]

    @property
    def working_distance(self) -> float:
        return float(self._contact_in_optical()[2])

    def contact_pixel(self) -> np.ndarray:
        """Where the undeformed probe side at the front plane appears: config/vision.yaml's contact_pixel."""
        return self.camera.project(self._contact_in_optical())

    def probe_pose(self, s: float, penetration: float = 0.0, yaw: float = 0.0) -> np.ndarray:
        """T_world_probe with the probe touching the contour at arc length ``s``, rotated by ``yaw`` about its axis."""
        c = self.contour.point(s)
        n = self.contour.normal(s)  # out of the material
        axis_xy = c + n * (self.probe_radius - penetration)
        z = np.array([0.0, 0.0, -1.0])
        y = np.array([-n[0], -n[1], 0.0])
        x = np.cross(y, z)
        R = np.column_stack([x, y, z]) @ _rot_z(yaw)
        return self.T_world_wp @ _pose(R, np.array([axis_xy[0], axis_xy[1], -self.tip_depth]))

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

    def frame(self, s: float, penetration: float = 0.0, yaw: float = 0.0,
              contact_pixel: np.ndarray | None = None) -> Frame:
        """Pose robot 2 (IK on the sim's true URDF) and render camera 2."""
        self.scene.pose_frame("probe", self.probe_pose(s, penetration, yaw), "robot2")
        T_opt = self.scene.frame_pose("camera2_optical_frame")
        img = self.scene.render("camera2")
        cp = self.contact_pixel() if contact_pixel is None else contact_pixel
        s_gt, angle, kappa = self.ground_truth(T_opt, cp)
        return Frame(np.ascontiguousarray(img[..., :3]), s_gt, angle, kappa, T_opt)


def render_sequence(scene: CameraTwoScene, s0: float, n: int, ds: float, penetration: float = 0.006,
                    yaw_amplitude_deg: float = 6.0) -> list[Frame]:
    """``n`` frames from arc length ``s0`` every ``ds`` m, the probe's yaw swinging (a theta error to measure)."""
    return [scene.frame(s0 + ds * i, penetration, np.radians(yaw_amplitude_deg * np.sin(i / 5.0)))
            for i in range(n)]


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
    """Angle RMS, curvature errors (median relative where |curvature| > 2 1/m, absolute elsewhere),
    fraction of frames with output."""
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
