"""A pinhole RGB camera rendered by PyBullet's software renderer.

Cameras 1 and 2 of docs/reference_task.md (the cell): camera 1 (on robot 1's flange)
looks at the people, camera 2 (on robot 2) at the workpiece's contour. Poses are
given as REP-103 optical frames (z forward, x right, y down), as in the
interface contract's ``camera1_optical_frame`` / ``camera2_optical_frame``.

The OpenGL projection matrix is built *from* the intrinsics ``K`` so that the
rendered image and :meth:`Camera.intrinsics` (the ``CameraInfo``) agree
exactly: a world point ``p`` appears at the pixel ``K [R|t] p`` says, with
OpenCV/ROS pixel conventions (integer coordinates at pixel centres, ``u`` to the
right, ``v`` down, origin at the top-left pixel's centre).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pybullet as p

# optical frame (z forward, y down) -> OpenGL eye frame (z backwards, y up)
_OPTICAL_TO_GL = np.diag([1.0, -1.0, -1.0, 1.0])


def _check_pose(T: np.ndarray) -> np.ndarray:
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ValueError("T_world_optical must be a finite 4x4 matrix")
    return T


class Camera:
    """An RGB camera of ``width`` x ``height`` pixels with square pixels and a centred principal point.

    Parameters
    ----------
    client:
        PyBullet physics client id.
    width, height:
        Image size [px].
    fov_y_deg:
        Vertical field of view [deg]; ``fy = (height / 2) / tan(fov_y / 2)`` and ``fx = fy``.
    near, far:
        Clipping distances [m] along the optical axis; nothing outside them is drawn.
    noise_std:
        Standard deviation of additive Gaussian pixel noise [intensity levels of 0..255];
        0 renders noise-free images.
    seed:
        Seed of the noise generator.
    light_direction:
        Direction towards the light in the world frame (a lamp above, in front of the cell).
    shadow:
        Render shadows (slower with the tiny renderer).
    """

    def __init__(
        self,
        client: int,
        width: int = 320,
        height: int = 240,
        fov_y_deg: float = 50.0,
        near: float = 0.02,
        far: float = 10.0,
        noise_std: float = 2.0,
        seed: int = 0,
        light_direction: Sequence[float] = (0.4, -0.6, 1.0),
        shadow: bool = False,
    ) -> None:
        if int(width) < 2 or int(height) < 2:
            raise ValueError(f"image size must be at least 2x2 px, got {width}x{height}")
        if not (0.0 < fov_y_deg < 180.0):
            raise ValueError(f"fov_y_deg must be in (0, 180), got {fov_y_deg}")
        if not (0.0 < near < far) or not math.isfinite(far):
            raise ValueError(f"need 0 < near < far < inf, got near={near}, far={far}")
        if not (noise_std >= 0.0):
            raise ValueError(f"noise_std must be >= 0, got {noise_std}")
        self.client = client
        self.width = int(width)
        self.height = int(height)
        self.fov_y_deg = float(fov_y_deg)
        self.near = float(near)
        self.far = float(far)
        self.noise_std = float(noise_std)
        self.light_direction = [float(v) for v in light_direction]
        self.shadow = bool(shadow)
        self._rng = np.random.default_rng(seed)
        fy = 0.5 * self.height / math.tan(math.radians(self.fov_y_deg) / 2.0)
        self.K = np.array(
            [[fy, 0.0, 0.5 * (self.width - 1)], [0.0, fy, 0.5 * (self.height - 1)], [0.0, 0.0, 1.0]]
        )
        self._projection_gl = self._gl_projection()
        self.last_depth: np.ndarray | None = None
        self.last_segmentation: np.ndarray | None = None

    def _gl_projection(self) -> np.ndarray:
        """OpenGL projection that puts the optical ray of pixel (u, v) on that pixel.

        PyBullet's tiny renderer samples column ``u`` at NDC ``x = 2 u / W - 1``
        and the row ``v`` counted from the top at NDC ``y = 1 - 2 (v + 1) / H``
        (its rows are stored bottom-up and flipped on output; tests/sim/test_camera.py
        checks this against rendered spheres). With ``u = fx X / Z + cx`` and
        ``v = fy Y / Z + cy`` in the optical frame and ``(X, Y, Z) = (x, -y, -z)``
        of the OpenGL eye frame, the first two rows follow; the depth rows are the
        standard perspective ones.
        """
        W, H = self.width, self.height
        fx, fy, cx, cy = self.K[0, 0], self.K[1, 1], self.K[0, 2], self.K[1, 2]
        n, f = self.near, self.far
        return np.array(
            [
                [2.0 * fx / W, 0.0, 1.0 - 2.0 * cx / W, 0.0],
                [0.0, 2.0 * fy / H, 2.0 * (cy + 1.0) / H - 1.0, 0.0],
                [0.0, 0.0, -(f + n) / (f - n), -2.0 * f * n / (f - n)],
                [0.0, 0.0, -1.0, 0.0],
            ]
        )

    def intrinsics(self) -> dict:
        """``CameraInfo`` content: ``K`` (3x3), ``D`` (5 zeros, plumb_bob), ``R`` (identity), ``P`` (3x4)."""
        return {
            "K": self.K.copy(),
            "D": np.zeros(5),
            "R": np.eye(3),
            "P": np.hstack([self.K, np.zeros((3, 1))]),
            "width": self.width,
            "height": self.height,
            "distortion_model": "plumb_bob",
        }

    def project(self, T_world_optical: np.ndarray, p_world: np.ndarray) -> tuple:
        """Pixel ``(u, v)`` of world point(s) ``p_world`` ((3,) or (N, 3)) [m].

        Points at or behind the camera's centre give ``nan``.
        """
        T = _check_pose(T_world_optical)
        pts = np.atleast_2d(np.asarray(p_world, dtype=float))
        if pts.shape[-1] != 3:
            raise ValueError("p_world must have 3 coordinates per point")
        local = (pts - T[:3, 3]) @ T[:3, :3]
        z = local[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.where(z > 0.0, self.K[0, 0] * local[:, 0] / z + self.K[0, 2], np.nan)
            v = np.where(z > 0.0, self.K[1, 1] * local[:, 1] / z + self.K[1, 2], np.nan)
        if np.ndim(p_world) == 1:
            return float(u[0]), float(v[0])
        return u, v

    def view_matrix(self, T_world_optical: np.ndarray) -> np.ndarray:
        """World -> OpenGL eye transform (4x4) for a camera at ``T_world_optical``."""
        return np.linalg.inv(_check_pose(T_world_optical) @ _OPTICAL_TO_GL)

    def render(self, T_world_optical: np.ndarray) -> np.ndarray:
        """``(height, width, 3)`` uint8 RGB image seen from ``T_world_optical``.

        The depth [m along the optical axis] and PyBullet's segmentation mask
        (body id + (link index + 1) << 24 per pixel, -1 for background) of the
        same render are kept in ``last_depth`` and ``last_segmentation``.
        """
        view = self.view_matrix(T_world_optical)
        _, _, rgba, depth, seg = p.getCameraImage(
            self.width,
            self.height,
            viewMatrix=view.T.reshape(-1).tolist(),  # PyBullet takes column-major 4x4 matrices
            projectionMatrix=self._projection_gl.T.reshape(-1).tolist(),
            lightDirection=self.light_direction,
            shadow=int(self.shadow),
            renderer=p.ER_TINY_RENDERER,
            flags=p.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX,
            physicsClientId=self.client,
        )
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(self.height, self.width, 4)[:, :, :3]
        zbuf = np.asarray(depth, dtype=float).reshape(self.height, self.width)
        n, f = self.near, self.far
        self.last_depth = f * n / (f - (f - n) * zbuf)
        self.last_segmentation = np.asarray(seg).reshape(self.height, self.width)
        if self.noise_std > 0.0:
            # float32 draws: a 320x240 frame's noise costs ~1 ms instead of ~4
            noisy = rgb + np.float32(self.noise_std) * self._rng.standard_normal(rgb.shape, dtype=np.float32)
            rgb = np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
        else:
            rgb = np.ascontiguousarray(rgb)
        return rgb
